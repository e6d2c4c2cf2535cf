"""The chest board's serial protocol, parsed without I/O.

115200 baud, ASCII lines. At boot a header ``#huggiechest v1 ms,pressure_pa,mic``, then one
line per sample ``ms,pressure_pa,mic*CS``: the board's millis, the BME680 pressure in pascal,
the MAX4466 peak-to-peak amplitude in ADC counts (0-1023), and two hex digits, the XOR of every
byte before ``*`` (the NMEA convention), so line noise is caught instead of read as a squeeze.
"""

from __future__ import annotations

import functools
import operator
from dataclasses import dataclass

HEADER_PREFIX = b"#huggiechest "
PROTOCOL_VERSION = b"v1"
COLUMNS = b"ms,pressure_pa,mic"
MAX_LINE = 64  # a sample line is at most ~30 bytes; anything longer is noise
PRESSURE_RANGE = (30_000.0, 110_000.0)  # the BME680's rated 300-1100 hPa
MIC_RANGE = (0, 1023)
MS_MAX = 2**32 - 1  # Arduino millis() is an unsigned long
_PRINTABLE = bytes(range(32, 127))

FAULT_KINDS = (
    "garbage",  # bytes that are not printable ASCII
    "truncated",  # no checksum: a partial line (a dropped byte run, a cut cable)
    "bad_checksum",
    "malformed",  # wrong number of fields or a field that is not a number
    "out_of_range",
    "overlong",
    "bad_header",  # a header of a protocol version we do not speak
)


@dataclass(frozen=True, slots=True)
class Reading:
    ms: int
    pressure_pa: float
    mic: int


@dataclass(frozen=True, slots=True)
class Header:
    version: str


@dataclass(frozen=True, slots=True)
class Fault:
    kind: str
    detail: str


Parsed = Reading | Header | Fault


def checksum(data: bytes) -> int:
    """XOR of every byte (what the firmware computes over the bytes before ``*``)."""
    return functools.reduce(operator.xor, data, 0)


def format_line(ms: int, pressure_pa: float, mic: int) -> bytes:
    """A sample line exactly as the firmware writes it (pressure with two decimals)."""
    body = b"%d,%.2f,%d" % (ms, pressure_pa, mic)
    return b"%s*%02X\r\n" % (body, checksum(body))


def header_line() -> bytes:
    return HEADER_PREFIX + PROTOCOL_VERSION + b" " + COLUMNS + b"\r\n"


def parse_line(raw: bytes) -> Parsed | None:
    """Parse one line (with or without its line ending); None for an empty line."""
    line = raw.strip(b"\r\n ")
    if not line:
        return None
    if len(line) > MAX_LINE:
        return Fault("overlong", f"{len(line)} bytes")
    if line.translate(None, _PRINTABLE):
        return Fault("garbage", repr(line[:20]))
    if line[0] == 35:  # '#'
        return _parse_header(line)
    body, star, cs = line.rpartition(b"*")
    if not star:
        return Fault("truncated", repr(line[:20]))
    if len(cs) != 2:
        return Fault("truncated" if len(cs) < 2 else "malformed", f"checksum field {cs!r}")
    try:
        expected = int(cs, 16)
    except ValueError:
        return Fault("malformed", f"checksum field {cs!r}")
    if checksum(body) != expected:
        return Fault("bad_checksum", f"{body!r} has {checksum(body):02X}, line says {cs!r}")
    parts = body.split(b",")
    if len(parts) != 3:
        return Fault("malformed", f"{len(parts)} fields in {body!r}")
    try:
        ms, pressure, mic = int(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        return Fault("malformed", repr(body))
    if not 0 <= ms <= MS_MAX:
        return Fault("out_of_range", f"ms {ms}")
    if not PRESSURE_RANGE[0] <= pressure <= PRESSURE_RANGE[1]:  # also rejects nan
        return Fault("out_of_range", f"pressure {parts[1]!r} Pa")
    if not MIC_RANGE[0] <= mic <= MIC_RANGE[1]:
        return Fault("out_of_range", f"mic {mic}")
    return Reading(ms, pressure, mic)


def _parse_header(line: bytes) -> Parsed:
    if not line.startswith(HEADER_PREFIX):
        return Fault("bad_header", repr(line[:40]))
    fields = line[len(HEADER_PREFIX) :].split(b" ")
    if len(fields) != 2 or fields[0] != PROTOCOL_VERSION or fields[1] != COLUMNS:
        return Fault("bad_header", repr(line[:40]))
    return Header(fields[0].decode())
