"""The bus tools' pure parts, without a bus: statistics, formatting, parsing, options.

One file for the tools that share the option parser and the printers (common/tools/bus_*),
so a change to the shared parts is tested against every action at once.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.cli import _bus_options, build_parser, main, source_from
from common.display import duration as duration_text
from common.display import (
    encoding_kind,
    format_message,
    hz_line,
    message_json,
    service_rows,
    table,
    value_text,
)
from common.messages import (
    ArmCommand,
    ArmState,
    BehaviorDecision,
    ChestSample,
    DepthFrame,
    GestureEstimate,
    Heartbeat,
    Message,
    ServiceStatus,
    Speech,
    message_types,
    wire_encoding,
)
from common.rates import KeyTally, SeqGaps, Stream, intervals
from common.tools.bus_keys import declared_publishers, keys_rows
from common.tools.bus_list import list_settled
from common.tools.bus_taps import no_match_note
from common.tools.bus_wire import Header, peek, senders_of
from tests.unit.test_messages import message_strategy

pytestmark = pytest.mark.unit

T = 1_700_000_000.25
KEY = "huggiebot/huggie/x"


def status(service: str = "arms", **over: object) -> ServiceStatus:
    fields: dict[str, object] = {
        "seq": 1,
        "t": T,
        "service": service,
        "state": "running",
        "uptime_s": 125.0,
        "received": 10,
        "published": 20,
        "dropped_invalid": 2,
        "dropped_overflow": 1,
        "handler_errors": 4,
        "detail": {},
        **over,
    }
    return ServiceStatus(**fields)  # type: ignore[arg-type]


# encodings ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(message_types()))
def test_every_kind_has_an_encoding_that_names_it(kind: str) -> None:
    cls = message_types()[kind]
    text = wire_encoding(cls)
    assert text == f"application/msgpack;huggiebot.{kind}.v{cls.VERSION}"
    parsed = zenoh.Encoding(text)
    assert str(parsed) == text
    assert parsed == zenoh.Encoding("application/msgpack").with_schema(
        f"huggiebot.{kind}.v{cls.VERSION}"
    )
    assert encoding_kind(str(parsed)) == (kind, cls.VERSION)


def test_foreign_encodings_are_not_taken_for_ours() -> None:
    for text in ("zenoh/bytes", "application/msgpack", "application/json;huggiebot.x.v1"):
        assert encoding_kind(text) is None


# rates -------------------------------------------------------------------------------------
def test_intervals_of_a_steady_stream() -> None:
    got = intervals([0.0, 0.1, 0.2, 0.3, 0.4])
    assert got is not None
    assert got.count == 5
    assert got.rate_hz == pytest.approx(10.0)
    assert got.mean_s == pytest.approx(0.1)
    assert got.std_s == pytest.approx(0.0, abs=1e-12)
    assert (got.min_s, got.max_s) == pytest.approx((0.1, 0.1))


def test_intervals_jitter_is_the_population_std() -> None:
    got = intervals([0.0, 0.1, 0.3, 0.4])  # intervals 0.1, 0.2, 0.1
    assert got is not None
    assert got.mean_s == pytest.approx(0.4 / 3)
    assert got.std_s == pytest.approx(
        math.sqrt(((0.1 - 0.4 / 3) ** 2 * 2 + (0.2 - 0.4 / 3) ** 2) / 3)
    )
    assert (got.min_s, got.max_s) == pytest.approx((0.1, 0.2))


def test_fewer_than_two_arrivals_have_no_interval() -> None:
    assert intervals([]) is None
    assert intervals([1.0]) is None


def test_sequence_gaps_count_places_and_missing_numbers() -> None:
    gaps = SeqGaps()
    for seq in (1, 2, 3, 6, 7, 10):
        gaps.add(seq)
    assert (gaps.gaps, gaps.missing, gaps.back) == (2, 4, 0)


def test_a_restart_counts_as_back_and_counting_starts_afresh() -> None:
    gaps = SeqGaps()
    for seq in (5, 6, 1, 2, 2, 3):
        gaps.add(seq)
    assert (gaps.gaps, gaps.missing, gaps.back) == (0, 0, 2)


def test_the_window_slides_and_new_arrivals_are_taken_once() -> None:
    stream = Stream(window=3)
    for i, at in enumerate((0.0, 1.0, 1.5, 2.0)):
        stream.add(at, i + 1)
    got = stream.stats()
    assert got is not None and got.count == 3
    assert got.mean_s == pytest.approx(0.5)
    assert stream.total == 4
    assert stream.take_new() == 4
    assert stream.take_new() == 0


def test_a_window_needs_two_messages() -> None:
    with pytest.raises(ValueError, match="at least two"):
        Stream(window=1)


def test_key_tally_rate_is_over_the_window() -> None:
    tally = KeyTally()
    for _ in range(9):
        tally.add("chest_sample v1", "e", ["sensor"])
    assert tally.rate_hz(2.0) == pytest.approx(4.5)
    assert tally.senders == {"sensor"}
    assert tally.rate_hz(0.0) == 0.0


# one line per message ----------------------------------------------------------------------
def test_small_arrays_are_inline_on_one_line() -> None:
    angles = np.arange(12, dtype=float).reshape(2, 6) / 4
    msg = ArmState(seq=1, t=T, phase="rest", angles_deg=angles, torques_nm=np.zeros((2, 6)))
    line = format_message(KEY, msg)
    assert "\n" not in line
    assert "angles_deg=[[0,0.25,0.5,0.75,1,1.25],[1.5,1.75,2,2.25,2.5,2.75]]" in line


def test_large_arrays_are_summarised() -> None:
    frame = DepthFrame(
        seq=3, t=T, depth_mm=np.zeros((48, 64), np.uint16), fx=500.0, fy=500.0, cx=32.0, cy=24.0
    )
    assert "depth_mm=<uint16 48x64>" in format_message(KEY, frame)
    fields = json.loads(message_json(KEY, frame))["fields"]
    assert fields["depth_mm"] == {"dtype": "uint16", "shape": [48, 64], "summary": True}


def test_gesture_probabilities_are_labelled() -> None:
    msg = GestureEstimate(
        seq=1,
        t=T,
        window_end_seq=9,
        label="hold",
        probabilities=(0.91, 0.05, 0.04, 0.0),
        latency_ms=3.0,
        gap=False,
    )
    assert "probabilities={hold:.91,rub:.05,pat:.04,squeeze:.00}" in format_message(KEY, msg)
    decision = BehaviorDecision(
        seq=1,
        t=T,
        index=0,
        trigger="rub",
        mode="modal",
        probabilities=(0.0, 1.0, 0.0, 0.0),
        draw=0.5,
        chosen="rub",
        excluded=("pat",),
    )
    line = format_message(KEY, decision)
    assert "probabilities={hold:.00,rub:1,pat:.00,squeeze:.00}" in line
    assert "excluded=(pat)" in line


def test_text_with_spaces_or_line_breaks_is_quoted() -> None:
    line = format_message(KEY, Speech(seq=1, t=T, text="hello there\nfriend"))
    assert line.endswith('text="hello there\\nfriend"')
    assert value_text("plain") == "plain"
    assert value_text({"gesture": "rub", "n": 2}) == "{gesture:rub,n:2}"


def test_fields_can_be_chosen() -> None:
    msg = ChestSample(seq=7, t=T, pressure_pa=100_000.5, mic=3)
    line = format_message(KEY, msg, ["mic", "seq"])
    assert line.endswith(f"{KEY} chest_sample mic=3 seq=7")
    got = json.loads(message_json(KEY, msg, ["mic"], skew_s=-40.0))
    assert got == {"key": KEY, "kind": "chest_sample", "fields": {"mic": 3}, "skew_s": -40.0}


def test_echo_lines_keep_the_known_form() -> None:
    line = format_message(KEY, ChestSample(seq=7, t=T, pressure_pa=100_000.5, mic=3))
    stamp, key, kind, *fields = line.split(" ")
    assert (key, kind, fields) == (KEY, "chest_sample", ["seq=7", "pressure_pa=100000.5", "mic=3"])
    assert stamp == time.strftime("%H:%M:%S", time.localtime(T)) + ".250"


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_every_message_is_one_line_and_one_json_object(data: st.DataObject) -> None:
    for cls in message_types().values():
        msg: Message = data.draw(message_strategy(cls))
        line = format_message(KEY, msg)
        assert len(line.splitlines()) == 1
        text = message_json(KEY, msg)
        assert len(text.splitlines()) == 1
        assert set(json.loads(text)["fields"]) == set(cls._names)


# tables ------------------------------------------------------------------------------------
def test_table_columns_line_up() -> None:
    out = table(("A", "LONGER"), [["x", "1"], ["yyyy", "22"]]).splitlines()
    assert out == ["A     LONGER", "x     1", "yyyy  22"]


def test_durations_read_well() -> None:
    assert [duration_text(s) for s in (5, 185, 7620, 273600)] == ["5s", "3m05s", "2h07m", "3d04h"]


def test_service_rows_from_tokens_and_statuses() -> None:
    alive = {("huggie", "arms"), ("huggie", "vision")}
    statuses = {("huggie", "arms"): status(), ("huggie", "gone"): status("gone", state="failed")}
    rows = service_rows(alive, statuses)
    assert rows == [
        ["huggie", "arms", "running", "2m05s", "10", "20", "3", "4"],
        ["huggie", "gone", "failed (no token)", "2m05s", "10", "20", "3", "4"],
        ["huggie", "vision", "alive", "-", "-", "-", "-", "-"],
    ]


def test_hz_line_names_rate_jitter_and_gaps() -> None:
    stream = Stream(window=10)
    for i, seq in enumerate((1, 2, 4)):
        stream.add(i * 0.02, seq)
    line = hz_line(KEY, stream.stats(), stream.seq, stream.take_new())
    assert line.startswith(f"{KEY}: rate 50.00 Hz  mean 20.0 ms  std 0.0 ms")
    assert line.endswith("window 3  gaps 1 (1 missing)")
    assert "(no new messages)" in hz_line(KEY, stream.stats(), stream.seq, stream.take_new())
    assert "no interval yet" in hz_line(KEY, None, SeqGaps(), 1)


# the tools' pure helpers -------------------------------------------------------------------
def test_peek_reads_the_head_only() -> None:
    frame = DepthFrame(
        seq=42, t=T, depth_mm=np.ones((480, 640), np.uint16), fx=1.0, fy=1.0, cx=0.0, cy=0.0
    )
    assert peek(frame.encode()) == Header("depth_frame", 1, 42)
    assert peek(ChestSample(seq=3, t=T, pressure_pa=1e5, mic=1).encode()) == Header(
        "chest_sample", 1, 3
    )
    for garbage in (b"", b"garbage", b"\x93\x01\x02\x03", b"\x91\xa1x", b"\xc1" * 4):
        assert peek(garbage) is None


def test_list_waits_for_every_status_and_a_quiet_moment() -> None:
    a, b = ("huggie", "a"), ("huggie", "b")
    assert not list_settled(0.2, 0.2, {a}, [a])  # too early
    assert not list_settled(1.0, 0.1, {a}, [a])  # a token just came
    assert not list_settled(1.0, 1.0, {a, b}, [a])  # b has not reported
    assert list_settled(1.0, 1.0, {a, b}, [a, b, ("huggie", "c")])


def test_no_match_note_names_the_closest_keys() -> None:
    seen = ["huggiebot/huggie/chest/sample", "huggiebot/huggie/arms/state", "huggiebot/r2/x/y"]
    note = no_match_note("huggiebot/huggie/chest/sampel", "huggie", seen, 3.0)
    assert "nothing on huggiebot/huggie/chest/sampel after 3 s" in note
    assert "closest to it: huggiebot/huggie/chest/sample" in note
    assert "robots publishing: huggie, r2" in no_match_note("huggiebot/nope/a", "nope", seen, 3.0)
    assert "nothing is published on this bus at all" in no_match_note("k", "huggie", [], 3.0)


def test_declared_publishers_come_from_the_access_table() -> None:
    assert declared_publishers("huggiebot/huggie/arms/command") == ("behavior",)
    assert declared_publishers("huggiebot/r2/camera/depth") == ("sim", "camera-sim")
    assert declared_publishers("huggiebot/huggie/no/such") is None
    assert declared_publishers("other/x") is None


def test_senders_come_from_the_messages_own_fields() -> None:
    cmd = ArmCommand(seq=1, t=T, sender="wizard", id="c1", kind="rest", params={})
    assert senders_of(peek(cmd.encode()), cmd.encode()) == ["wizard"]
    beat = Heartbeat(seq=1, t=T, service="behavior", handled=3).encode()
    assert senders_of(peek(beat), beat) == ["behavior"]
    sample = ChestSample(seq=1, t=T, pressure_pa=1e5, mic=1).encode()
    assert senders_of(peek(sample), sample) == []
    assert senders_of(None, b"garbage") == []


def test_keys_rows_show_kind_encoding_and_publishers() -> None:
    tally = KeyTally()
    for _ in range(4):
        tally.add("arm_command v2", wire_encoding(ArmCommand), ["behavior"])
    raw = KeyTally()
    raw.add("?", "zenoh/bytes")
    rows = keys_rows({"huggiebot/huggie/arms/command": tally, "huggiebot/huggie/odd": raw}, 2.0)
    assert rows == [
        [
            "huggiebot/huggie/arms/command",
            "arm_command v2",
            "arm_command v2",
            "4",
            "2.0",
            "behavior",
            "behavior",
        ],
        ["huggiebot/huggie/odd", "?", "zenoh/bytes", "1", "0.5", "-", "-"],
    ]


# bus options before and after the action ---------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "bus"),
    [
        (["bus", "list", "--robot", "r2"], {"robot": "r2"}),
        (["bus", "--robot", "r2", "list"], {"robot": "r2"}),
        (["bus", "--robot", "r1", "echo", "x", "--robot", "r2"], {"robot": "r2"}),
        (
            ["bus", "hz", "k", "--bus-port", "9000", "--mode", "client", "--connect", "tcp/a:1"],
            {"port": "9000", "mode": "client", "connect": "tcp/a:1"},
        ),
        (["bus", "keys"], {}),
    ],
)
def test_bus_options_work_before_and_after_the_action(argv: list[str], bus: dict[str, str]) -> None:
    args = build_parser(only="bus").parse_args(argv)
    assert dict(source_from(args).overrides["bus"]) == bus


# every action with its positionals, and where a bus option can go: before the action, right
# after it, between its positionals, at the end
ACTION_LINES = {
    "list": ["list"],
    "keys": ["keys", "chest/*"],
    "hz": ["hz", "chest/sample"],
    "echo": ["echo", "chest/sample"],
    "pub": ["pub", "behavior/say", "speech", "text=hi"],
    "wait": ["wait", "sensor", "arms"],
}


def _with_robot_at(line: list[str], where: int) -> list[str]:
    return ["bus", *line[:where], "--robot", "r2", *line[where:]]


@pytest.mark.parametrize(
    ("action", "where"),
    [(a, w) for a, line in ACTION_LINES.items() for w in range(len(line) + 1)],
)
def test_every_action_takes_bus_options_anywhere(action: str, where: int) -> None:
    line = ACTION_LINES[action]
    args = build_parser(only="bus").parse_args(_with_robot_at(line, where))
    assert args.action == action
    assert dict(source_from(args).overrides["bus"]) == {"robot": "r2"}
    plain = build_parser(only="bus").parse_args(["bus", *line])
    same = {k: v for k, v in vars(plain).items() if k != "robot"}
    assert {k: v for k, v in vars(args).items() if k != "robot"} == same


def test_pub_options_between_its_positionals() -> None:
    argv = ["bus", "pub", "k", "--count", "3", "chest_sample", "--log-level", "debug", "mic=1"]
    args = build_parser(only="bus").parse_args(argv)
    assert (args.keyexpr, args.kind, args.fields, args.count) == ("k", "chest_sample", ["mic=1"], 3)
    assert source_from(args).overrides["log"] == {"level": "debug"}


def test_logging_options_after_the_action() -> None:
    args = build_parser(only="bus").parse_args(["bus", "list", "--log-level", "debug"])
    assert source_from(args).overrides["log"] == {"level": "debug"}


def test_an_actions_own_option_of_the_same_name_is_kept() -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="action")
    sub.add_parser("own").add_argument("--robot", type=int, default=5)
    sub.add_parser("plain")
    _bus_options(parser)
    assert parser.parse_args(["own"]).robot == 5
    assert parser.parse_args(["plain", "--robot", "r2"]).robot == "r2"
    assert parser.parse_args(["--robot", "r1", "plain"]).robot == "r1"


def test_other_commands_with_actions_still_parse() -> None:
    args = build_parser(only="synth").parse_args(["synth", "corpus", "/tmp/x", "--robot", "r2"])
    assert args.users == 32 and args.robot == "r2"


def test_an_option_after_the_action_reaches_the_configuration(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bus", "list", "--robot", "Not A Robot"]) == 2
    assert "robot" in capsys.readouterr().err


def test_wait_counts_a_service_up_only_when_alive_and_running() -> None:
    from common.tools.bus_wait import not_up

    wanted = ["a", "b", "c", "d"]
    alive = {"b", "c", "d"}
    statuses = {"c": status(state="failed"), "d": status(), "a": status()}
    why = not_up(wanted, alive, statuses)
    assert list(why) == ["a", "b", "c"]
    assert "no liveliness token" in why["a"]  # a stale status does not make it alive
    assert "no status yet" in why["b"]
    assert "'failed'" in why["c"]
    assert not_up(["d"], alive, statuses) == {}


def test_wait_run_with_a_routers_settings_is_a_client_of_that_router() -> None:
    from common.config import BusSettings
    from common.tools.bus_wait import as_client

    router = BusSettings(mode="router", port=7999)
    client = as_client(router)
    assert client.mode == "client"
    assert client.connect_endpoints() == ("tcp/127.0.0.1:7999",)
    assert client.listen_endpoints() == ()
    peer = BusSettings(mode="peer")
    assert as_client(peer) is peer


def test_options_may_come_between_a_commands_positional_arguments() -> None:
    """``record info --robot X FILE``: options anywhere among the positionals, as for bus."""
    args = build_parser(only="record").parse_args(["record", "info", "--robot", "r2", "a.mcap"])
    assert args.what == ["info", "a.mcap"] and args.robot == "r2"
    args = build_parser(only="train").parse_args(["train", "--quick", "c", "--seed", "3"])
    assert str(args.corpus) == "c" and args.seed == 3 and args.quick
