"""What a replay puts, and when: selection, stand-ins, renaming, speed, restamping."""

from __future__ import annotations

import pytest

from common.messages import ChestSample, decode_any
from common.recording import LIVELINESS, NS, Record, classify, liveliness_payload
from common.replay_plan import ReplayOptions, plan
from tests.helpers.sample_messages import sample_message

pytestmark = pytest.mark.unit

T0 = 1_800_000_000.0


def _records() -> list[Record]:
    out = [Record("huggiebot/huggie/alive/sensor", LIVELINESS, 0, 0, 0, liveliness_payload(True))]
    out[0] = Record(out[0].key, LIVELINESS, int(T0 * NS), int(T0 * NS), 0, out[0].payload)
    for i in range(100):  # 10 s: chest samples at 10 Hz, and a user now and then
        t = T0 + i / 10
        chest = ChestSample(seq=i + 1, t=t, pressure_pa=100_800.0, mic=3)
        out.append(classify("huggiebot/huggie/chest/sample", chest.encode(), round(t * NS)))
        if i % 10 == 0:
            user = sample_message("vision/user", i + 1, t)
            out.append(classify("huggiebot/huggie/vision/user", user.encode(), round(t * NS)))
    return out


def test_by_default_everything_is_played_with_its_spacing_and_bytes() -> None:
    recs = _records()
    played = list(plan(recs, ReplayOptions()))
    assert [r for _due, r in played] == recs
    dues = [due for due, _r in played]
    assert dues[-1] == pytest.approx(9.9)
    assert dues == sorted(dues)


def test_speed_divides_the_spacing() -> None:
    played = list(plan(_records(), ReplayOptions(speed=5.0)))
    assert played[-1][0] == pytest.approx(9.9 / 5)


def test_include_exclude_and_stand_in_select_keys() -> None:
    only_chest = {r.key for _d, r in plan(_records(), ReplayOptions(include=("chest/*",)))}
    assert only_chest == {"huggiebot/huggie/chest/sample"}
    no_chest = {r.key for _d, r in plan(_records(), ReplayOptions(exclude=("chest/**",)))}
    assert "huggiebot/huggie/chest/sample" not in no_chest and len(no_chest) == 2
    sensor = {r.key for _d, r in plan(_records(), ReplayOptions(stand_in=("sensor",)))}
    assert sensor == {"huggiebot/huggie/chest/sample", "huggiebot/huggie/alive/sensor"}
    vision = {r.key for _d, r in plan(_records(), ReplayOptions(stand_in=("vision",)))}
    assert vision == {"huggiebot/huggie/vision/user"}


def test_a_time_range_starts_with_the_tokens_alive_then() -> None:
    played = list(plan(_records(), ReplayOptions(start_s=5.0, end_s=7.0)))
    first_due, first = played[0]
    assert first.kind == LIVELINESS and first.alive and first_due == 0.0
    chest = [r for _d, r in played if r.kind == "chest_sample"]
    assert [r.sequence for r in chest] == list(range(51, 72))
    assert played[1][0] == 0.0


def test_another_robot_id() -> None:
    keys = {r.key for _d, r in plan(_records(), ReplayOptions(robot="lab2"))}
    assert all(k.startswith("huggiebot/lab2/") for k in keys)


def test_restamping_moves_t_by_one_shift_and_keeps_seq() -> None:
    now = T0 + 3600.0
    played = list(plan(_records(), ReplayOptions(start_s=2.0), restamp_to=now))
    msgs = [decode_any(r.payload) for _d, r in played if r.kind == "chest_sample"]
    assert msgs[0].t == pytest.approx(now)
    assert msgs[10].t - msgs[0].t == pytest.approx(1.0)
    assert msgs[0].seq == 21


@pytest.mark.parametrize(
    "bad",
    [
        {"speed": 0.0},
        {"start_s": 5.0, "end_s": 4.0},
        {"stand_in": ("nobody",)},
    ],
)
def test_bad_options_are_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        ReplayOptions(**bad)  # type: ignore[arg-type]


SECURE = {"HUGGIEBOT_MODE": "client", "HUGGIEBOT_CERTS": "C"}


@pytest.mark.parametrize(
    ("env", "stand_in", "expected"),
    [
        (SECURE, ("sensor", "vision"), ["sensor", "vision"]),
        (SECURE, (), ["observer"]),
        ({**SECURE, "HUGGIEBOT_IDENTITY": "wizard"}, ("sensor",), ["wizard"]),
        ({}, ("sensor", "vision"), ["observer"]),  # an open bus checks no certificate
    ],
)
def test_a_replay_on_a_secure_bus_presents_each_stand_ins_own_certificate(
    env: dict[str, str], stand_in: tuple[str, ...], expected: list[str]
) -> None:
    """One session per --as service, so the router's access table sees chest samples come from
    the sensor's certificate and users from vision's (one identity could put only its own)."""
    from pathlib import Path

    from common.config import Source
    from common.runtime import ServiceSettings
    from common.tools.replay import Player

    settings = ServiceSettings.load(Source(env=env))
    player = Player(settings, Path("x.mcap"), ReplayOptions(stand_in=stand_in))
    assert player.identities() == expected
