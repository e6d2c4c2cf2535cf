"""``huggiebot record``: the bus to MCAP files (like ``ros2 bag record``); ``record info FILE``.

The recorder (``common/tools/recorder.py``) subscribes to a key expression (the robot's whole
tree by default) and to the robot's liveliness tokens, and writes every sample as it came
(``common.recording``). SIGINT, SIGTERM and ``--duration`` finalise the file; a recorder
killed outright leaves a file readable up to its last chunk, and chunks are closed at least
every ``--flush`` seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import zenoh

from common import logs
from common.config import Source
from common.keys import Keys
from common.recording import METADATA_END, METADATA_RUN, NS, RecordingError, read_info
from common.runtime import ServiceSettings
from common.tools.recorder import Recorder
from common.tools.tool_keys import resolve_key


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Record the bus to MCAP: 'huggiebot record [KEYEXPR] -o FILE.mcap' (KEYEXPR relative "
        "to huggiebot/<robot>/ unless it starts with 'huggiebot/'; default: the robot's whole "
        "tree), or 'huggiebot record info FILE.mcap' to see what a recording holds. Ctrl-C, "
        "SIGTERM or --duration end it cleanly; gaps in the messages' sequence numbers are "
        "counted per key and reported at the end."
    )
    parser.add_argument(
        "what",
        nargs="*",
        metavar="KEYEXPR | info FILE",
        help="what to record, or 'info' and a recording",
    )
    parser.add_argument(
        "-o", "--output", type=Path, help="file to write (default huggiebot-<robot>-<time>.mcap)"
    )
    parser.add_argument(
        "--duration", type=float, default=0.0, help="stop after S seconds (0: until Ctrl-C)"
    )
    parser.add_argument(
        "--split-size", type=float, default=0.0, help="start a new file after MB megabytes (0: off)"
    )
    parser.add_argument(
        "--split-duration",
        type=float,
        default=0.0,
        help="start a new file after S seconds (0: off); files are named <output>_0, _1, ...",
    )
    parser.add_argument(
        "--flush", type=float, default=1.0, help="close a chunk at least every S seconds"
    )
    parser.add_argument(
        "--chunk-kb", type=int, default=256, help="chunk size before compression, in KiB"
    )
    parser.add_argument(
        "--compression",
        choices=("lz4", "zstd", "none"),
        default="lz4",
        help="chunk compression: lz4 (default: a third of zstd's CPU beside a live robot), "
        "zstd (files about 40%% smaller), none",
    )
    parser.add_argument(
        "--exclude",
        action="append",
        default=[],
        metavar="KEYEXPR",
        help="leave out keys matching (repeatable; relative to the robot like KEYEXPR), e.g. "
        "camera/depth: the simulated camera alone is about 16 MB/s",
    )
    parser.add_argument(
        "--no-liveliness", action="store_true", help="do not record liveliness changes"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("record", settings.log)
    if args.what[:1] == ["info"]:
        if len(args.what) != 2:
            print("huggiebot record info: give one FILE.mcap", file=sys.stderr)
            return 2
        return _info(Path(args.what[1]))
    if len(args.what) > 1:
        print("huggiebot record: give at most one KEYEXPR", file=sys.stderr)
        return 2
    keys = Keys(settings.bus.robot)
    keyexpr = resolve_key(keys, args.what[0]) if args.what else keys.all
    try:
        zenoh.KeyExpr(keyexpr)
    except zenoh.ZError as exc:
        print(f"huggiebot record: {keyexpr!r} is not a key expression: {exc}", file=sys.stderr)
        return 2
    output = args.output or Path(f"huggiebot-{keys.robot}-{time.strftime('%Y%m%d-%H%M%S')}.mcap")
    if output.suffix != ".mcap":
        output = output.with_name(output.name + ".mcap")
    recorder = Recorder(
        settings,
        keys,
        keyexpr,
        output,
        split_bytes=int(args.split_size * 1e6),
        split_s=args.split_duration,
        flush_s=args.flush,
        chunk_size=args.chunk_kb * 1024,
        compression=args.compression,
        liveliness=not args.no_liveliness,
        progress=not args.quiet,
        exclude=tuple(args.exclude),
    )
    return recorder.run(args.duration)


def _info(path: Path) -> int:
    try:
        info = read_info(path)
    except RecordingError as exc:
        print(f"huggiebot record info: {exc}", file=sys.stderr)
        return 2
    run_meta = info.metadata.get(METADATA_RUN, {})
    end = info.metadata.get(METADATA_END, {})
    print(f"file:      {info.path} ({info.size / 1e6:.2f} MB)")
    if not info.complete:
        print("complete:  no: the recorder did not finish; read up to its last whole chunk")
    robot, version = run_meta.get("robot", "?"), run_meta.get("huggiebot_version", "?")
    print(f"robot:     {robot} (huggiebot {version}, host {run_meta.get('host', '?')})")
    if run_meta.get("exclude"):
        print(f"left out:  {run_meta['exclude']} (on purpose, not lost)")
    if info.count:
        start = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info.first_ns / NS))
        print(f"start:     {start}")
    print(f"duration:  {info.duration_s:.1f} s")
    print(f"messages:  {info.count}")
    if end:
        print(
            f"missing:   {end.get('missing_by_seq', '?')} by sequence number, "
            f"{end.get('dropped_by_recorder', '?')} dropped by the recorder, "
            f"{end.get('undecodable', '?')} undecodable"
        )
    width = max((len(c.key) for c in info.channels), default=10)
    print(f"\n{'key':<{width}}  {'kind':<18} {'count':>8} {'rate':>9}")
    for c in info.channels:
        print(f"{c.key:<{width}}  {c.kind:<18} {c.count:>8} {c.rate_hz:>7.1f} Hz")
    return 0
