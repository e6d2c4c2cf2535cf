"""``huggiebot view``: the live bus or a recording in Rerun (signals, lanes, arms, depth, log).

Each message goes through ``common.view.bridge`` and is logged on two timelines: ``t``, the
message's own time (what the plots are drawn against), and ``received``, when the view (or, for
a file, the recorder) received it. A file is logged as fast as it reads; the live bus until
Ctrl-C or ``--duration``.
"""

from __future__ import annotations

import argparse
import functools
import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
import zenoh

from common import logs
from common.config import Source
from common.keys import ROOT, Keys, service_of_alive
from common.messages import Message, message_types
from common.recording import LIVELINESS, NS, RecordingError, read_records
from common.runtime import Service, ServiceSettings
from common.tools.tool_keys import resolve_key
from common.view import layout, sinks
from common.view.bridge import Bridge, Entry, Options

APP_ID = "huggiebot"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Look at the bus live, or at a recording (--file), in Rerun: chest pressure and mic "
        "with the true touch in colour, lanes of true, detected and robot gestures and of the "
        "behavior's states, class probabilities, joint torques (with the 20/40 Nm release "
        "thresholds) and angles, the arms in 3D, the depth camera with the attended person, "
        "and a log of decisions, speech, arm events and warnings. KEYEXPR is relative to "
        "huggiebot/<robot>/ unless it starts with 'huggiebot/' (default: the robot's whole "
        "tree; for a file, everything in it). Where the view goes: --save, --spawn or --web; "
        "with none, --spawn when a display is available ($DISPLAY or $WAYLAND_DISPLAY), "
        "otherwise --web. Viewers listen on 127.0.0.1 only."
    )
    parser.add_argument("keyexpr", nargs="?", help="what to show (default: everything)")
    parser.add_argument("--file", type=Path, metavar="FILE.mcap", help="a recording to show")
    sink = parser.add_mutually_exclusive_group()
    sink.add_argument("--save", type=Path, metavar="FILE.rrd", help="write a Rerun file")
    sink.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    sink.add_argument("--web", action="store_true", help="serve the web viewer and print its URL")
    parser.add_argument("--grpc-port", type=int, default=9876, help="the viewer's gRPC port (9876)")
    parser.add_argument("--web-port", type=int, default=9090, help="the web viewer's port (9090)")
    parser.add_argument(
        "--memory-limit",
        default="2GiB",
        help="what the viewer (--spawn) or the web server (--web) keeps at most (2GiB)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="live: stop after S seconds; --file --web: serve S seconds after the file "
        "(0: until Ctrl-C)",
    )
    parser.add_argument(
        "--start", type=float, default=0.0, help="--file: begin S seconds into the recording"
    )
    parser.add_argument("--end", type=float, help="--file: end S seconds into the recording")
    parser.add_argument(
        "--window",
        type=float,
        help="seconds each plot shows before the time cursor (default: 30 live; for a file, "
        "its whole span)",
    )
    parser.add_argument(
        "--depth-hz", type=float, default=2.0, help="depth frames per second shown (0: all)"
    )
    parser.add_argument(
        "--depth-step",
        type=int,
        choices=(1, 2, 4),
        default=2,
        help="keep every n-th depth pixel in each direction (2: a quarter of the data)",
    )


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("view", settings.log)
    keys = Keys(settings.bus.robot)
    pattern = _pattern(keys, args.keyexpr, for_file=args.file is not None)
    if pattern is None:
        print(f"huggiebot view: {args.keyexpr!r} is not a key expression", file=sys.stderr)
        return 2
    if args.file is not None and not args.file.is_file():
        print(f"huggiebot view: {args.file}: no such file", file=sys.stderr)
        return 2
    options = Options(
        depth_period_s=1.0 / args.depth_hz if args.depth_hz > 0 else 0.0,
        depth_step=args.depth_step,
    )
    bridge = Bridge(options)
    window = args.window if args.window is not None else layout.WINDOW_S
    blueprint = layout.blueprint(window)
    rr.init(APP_ID, default_blueprint=blueprint)
    try:
        server = _open_sink(args, blueprint)
    except (RuntimeError, OSError) as exc:  # sinks.SinkError, or rerun's own
        print(f"huggiebot view: {exc}", file=sys.stderr)
        return 1
    try:
        for path, archetype in bridge.static():
            rr.log(path, archetype, static=True)
        if args.file is None:
            return _live(settings, pattern, bridge, args.duration)
        try:
            span = _from_file(args.file, pattern, bridge, (args.start, args.end))
        except RecordingError as exc:
            print(f"huggiebot view: {exc}", file=sys.stderr)
            return 1
        if args.window is None and span is not None:  # the plots open on the whole recording
            rr.send_blueprint(layout.blueprint(span=span))
        if server is not None:
            _serve_until_stopped(args.duration)
        return 0
    finally:
        rr.disconnect()
        if server is not None:
            sinks.stop(server)


def _pattern(keys: Keys, keyexpr: str | None, *, for_file: bool) -> zenoh.KeyExpr | None:
    if keyexpr is None:
        text = f"{ROOT}/**" if for_file else keys.all
    else:
        text = resolve_key(keys, keyexpr)
    try:
        return zenoh.KeyExpr(text)
    except zenoh.ZError:
        return None


def sink_of(args: argparse.Namespace, display: bool) -> str:
    """``save``, ``spawn`` or ``web``: the one asked for, else a viewer window when there is
    a display to show it on, else the web viewer."""
    if args.save is not None:
        return "save"
    if args.spawn or (not args.web and display):
        return "spawn"
    return "web"


def _open_sink(
    args: argparse.Namespace, blueprint: rrb.Blueprint
) -> subprocess.Popen[bytes] | None:
    """Start the chosen sink; returns the web server process to stop at the end, if any."""
    sink = sink_of(args, sinks.has_display())
    if sink == "save":
        sinks.save(args.save, blueprint)
        return None
    if sink == "spawn":
        sinks.spawn(args.grpc_port, args.memory_limit, blueprint)
        print(f"huggiebot view: streaming to the viewer at {sinks.grpc_url(args.grpc_port)}")
        return None
    proc, url = sinks.serve_web(args.grpc_port, args.web_port, args.memory_limit, blueprint)
    print(f"huggiebot view: open {url}", flush=True)
    return proc


def _log(entries: list[Entry]) -> None:
    for path, archetype in entries:
        rr.log(path, archetype)


def _from_file(
    path: Path, pattern: zenoh.KeyExpr, bridge: Bridge, part: tuple[float, float | None]
) -> layout.Span | None:
    """Log a recording (``part``: from, to, seconds into it by receive time) as fast as it
    reads; returns the span of the logged messages' t (None when there were none)."""
    started = time.monotonic()
    shown = skipped = 0
    first, last = math.inf, -math.inf
    begin_ns: int | None = None
    start_s, end_s = part

    @functools.cache
    def keep(key: str) -> bool:
        return bool(pattern.intersects(zenoh.KeyExpr(key)))

    for record in read_records(path, keep=keep, note=lambda m: print(m, file=sys.stderr)):
        begin_ns = record.log_ns if begin_ns is None else begin_ns
        into_s = (record.log_ns - begin_ns) / NS
        if into_s < start_s:
            continue
        if end_s is not None and into_s > end_s:
            break
        rr.set_time("received", timestamp=record.log_ns / NS)
        if record.kind == LIVELINESS:
            rr.set_time("t", timestamp=record.log_ns / NS)
            _log(bridge.liveliness(service_of_alive(record.key), bool(record.alive)))
            shown += 1
            continue
        msg = record.message()
        if msg is None:
            skipped += 1
            continue
        rr.set_time("t", timestamp=msg.t)
        _log(bridge.entries(msg))
        first, last = min(first, msg.t), max(last, msg.t)
        shown += 1
    took = time.monotonic() - started
    note = f", {skipped} undecodable skipped" if skipped else ""
    print(f"huggiebot view: {shown} records from {path} in {took:.1f} s{note}", file=sys.stderr)
    return (first, last) if first <= last else None


def _serve_until_stopped(duration: float) -> None:
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    print("huggiebot view: the file is in the viewer; Ctrl-C to stop serving", flush=True)
    done.wait(duration if duration > 0 else None)


def _live(
    settings: ServiceSettings, pattern: zenoh.KeyExpr, bridge: Bridge, duration: float
) -> int:
    tool = Service("view", settings, announce=False)
    started = time.monotonic()

    def show(msg: Message, _key: str) -> None:
        rr.set_time("received", timestamp=time.time())
        rr.set_time("t", timestamp=msg.t)
        _log(bridge.entries(msg))

    def alive(service: str, up: bool) -> None:
        now = time.time()
        rr.set_time("received", timestamp=now)
        rr.set_time("t", timestamp=now)
        _log(bridge.liveliness(service, up))

    def check_duration() -> None:
        if duration and time.monotonic() - started >= duration:
            tool.stop()

    largest = max(cls.MAX_BYTES for cls in message_types().values())
    tool.subscribe_any(str(pattern), show, max_bytes=largest)
    tool.watch_alive(alive)
    tool.every(0.1, check_duration)
    return tool.run()
