"""The sensor's settings (section ``[sensor]``, env ``HUGGIEBOT_SENSOR_<FIELD>``) and the
command-line options that set them."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import ConfigError, setting
from common.options import Option
from services.sensor.serial_source import BAUD, port_problem


@dataclass(frozen=True)
class SensorSettings:
    port: str = setting(
        "/dev/ttyACM0",
        "serial port of the chest board: a device or a pyserial URL (socket://HOST:PORT, "
        "rfc2217://HOST:PORT for ser2net)",
    )
    baud: int = setting(BAUD, "serial speed", lo=1200, hi=4_000_000)
    min_rate_hz: float = setting(
        40.0, "status flags the rate and logs a warning below this (the board sends ~45 Hz)", lo=0
    )
    max_rate_hz: float = setting(
        50.0, "status flags the rate and logs a warning above this (the board sends ~45 Hz)", lo=0
    )

    def __post_init__(self) -> None:
        problem = port_problem(self.port)
        if problem is not None:
            raise ConfigError(f"sensor: port {self.port!r} is not a usable URL: {problem}")
        if self.max_rate_hz <= self.min_rate_hz:
            raise ConfigError(
                f"sensor: max_rate_hz ({self.max_rate_hz:g}) must be above "
                f"min_rate_hz ({self.min_rate_hz:g})"
            )


OPTIONS = (
    Option(
        "--port",
        "port",
        "serial port: a device, or a pyserial URL such as socket://127.0.0.1:7710 (the "
        "simulated board, a ser2net raw port) or rfc2217://HOST:PORT (ser2net with RFC 2217); "
        "default /dev/ttyACM0; env HUGGIEBOT_SENSOR_PORT",
    ),
    Option("--baud", "baud", "serial speed (default 115200)"),
    Option("--min-rate", "min_rate_hz", "low-rate warning threshold, Hz"),
    Option("--max-rate", "max_rate_hz", "high-rate warning threshold, Hz"),
)
