"""The chest board protocol: parser, checksum agreement with the firmware, every fault kind."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.sensor.protocol import (
    FAULT_KINDS,
    Fault,
    Header,
    Reading,
    checksum,
    format_line,
    header_line,
    parse_line,
)

pytestmark = pytest.mark.unit

FIRMWARE = Path(__file__).parents[2] / "services" / "sensor" / "firmware" / "huggiechest"


def test_example_lines_kept_with_the_sketch_parse_and_checksums_agree() -> None:
    lines = (FIRMWARE / "example_lines.txt").read_bytes().splitlines()
    assert isinstance(parse_line(lines[0]), Header)
    readings = [parse_line(line) for line in lines[1:]]
    assert readings == [
        Reading(0, 101325.42, 517),
        Reading(4294967295, 30000.0, 0),
        Reading(123, 110000.0, 1023),
        Reading(45, 99999.05, 7),
    ]
    for line in lines[1:]:
        body, _, cs = line.partition(b"*")
        assert checksum(body) == int(cs, 16)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler to build the firmware code")
def test_the_firmware_formatting_code_agrees_with_python(tmp_path: Path) -> None:
    """Compile the sketch's own protocol header for the host and compare line for line."""
    exe = tmp_path / "harness"
    subprocess.run(
        ["gcc", "-Wall", "-Werror", "-o", str(exe), str(FIRMWARE / "harness.c")],
        check=True,
        timeout=60,
    )
    cases = [
        (ms, centipa, mic)
        for ms in (0, 7, 86_400_000, 2**32 - 1)
        for centipa in (3_000_000, 10_132_542, 9_999_905, 11_000_000)
        for mic in (0, 5, 1023)
    ]
    stdin = "".join(f"{ms} {c} {mic}\n" for ms, c, mic in cases)
    out = subprocess.run(
        [str(exe)], input=stdin.encode(), capture_output=True, check=True, timeout=30
    ).stdout
    lines = out.split(b"\n")
    assert lines[0] == b"#huggiechest v1 ms,pressure_pa,mic" == header_line().rstrip(b"\r\n")
    for (ms, centipa, mic), line in zip(cases, lines[1:], strict=False):
        assert line + b"\n" == format_line(ms, centipa / 100, mic)
        assert parse_line(line) == Reading(ms, centipa / 100, mic)


@given(
    ms=st.integers(0, 2**32 - 1),
    centipa=st.integers(3_000_000, 11_000_000),
    mic=st.integers(0, 1023),
)
def test_every_valid_line_round_trips(ms: int, centipa: int, mic: int) -> None:
    assert parse_line(format_line(ms, centipa / 100, mic)) == Reading(ms, centipa / 100, mic)


@given(st.binary(max_size=100))
def test_arbitrary_bytes_never_raise_and_never_make_an_invalid_reading(raw: bytes) -> None:
    out = parse_line(raw)
    if isinstance(out, Reading):
        assert 30_000 <= out.pressure_pa <= 110_000 and 0 <= out.mic <= 1023
        assert 0 <= out.ms < 2**32


@given(st.data())
def test_a_flipped_byte_is_caught(data: st.DataObject) -> None:
    line = bytearray(format_line(1234, 101_325.42, 517).rstrip(b"\r\n"))
    i = data.draw(st.integers(0, line.index(b"*") - 1))
    new = data.draw(st.integers(32, 126).filter(lambda b: b != line[i]))
    line[i] = new
    assert isinstance(parse_line(bytes(line)), Fault)


@pytest.mark.parametrize(
    ("raw", "kind"),
    [
        (b"12,10\xff\x00,5*00", "garbage"),
        (b"1234,101325.42,5", "truncated"),
        (b"1234,101325.42,5*1", "truncated"),
        (b"1234,101325.42,517*00", "bad_checksum"),
        (b"1,2*" + b"%02X" % checksum(b"1,2"), "malformed"),
        (b"a,b,c*" + b"%02X" % checksum(b"a,b,c"), "malformed"),
        (b"1,2,3*ZZ", "malformed"),
        (format_line(1, 120_000.0, 5), "out_of_range"),
        (format_line(1, 101_000.0, 1024), "out_of_range"),
        (b"1,nan,5*" + b"%02X" % checksum(b"1,nan,5"), "out_of_range"),
        (b"1" * 80, "overlong"),
        (b"#huggiechest v2 ms,pressure_pa,mic", "bad_header"),
        (b"#error bme680 not found", "bad_header"),
    ],
)
def test_each_fault_kind(raw: bytes, kind: str) -> None:
    out = parse_line(raw)
    assert isinstance(out, Fault) and out.kind == kind
    assert kind in FAULT_KINDS


def test_blank_lines_are_nothing() -> None:
    assert parse_line(b"\r\n") is None
    assert parse_line(b"") is None
