"""Layered configuration, and one test per error path."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import pytest

from common import service_spec
from common.config import BusSettings, ConfigError, LogSettings, Source, load, setting
from common.keys import InvalidKeyError, Keys
from common.runtime import Option, Service, ServiceSettings, ServiceSpec

pytestmark = pytest.mark.unit


def bus(env: dict[str, str] | None = None, file: Path | None = None, **over: str) -> BusSettings:
    source = Source(file=file, env=env or {}, overrides={"bus": over}, overrides_are_text=True)
    return load(BusSettings, "bus", source)


def test_defaults_run_on_one_machine_without_a_router() -> None:
    s = bus()
    assert s.mode == "peer"
    assert s.multicast is False
    assert s.listen_endpoints() == ("tcp/127.0.0.1:7447", "tcp/127.0.0.1:0")
    assert s.connect_endpoints() == ("tcp/127.0.0.1:7447",)
    assert all("127.0.0.1" in e for e in s.listen_endpoints() + s.connect_endpoints())


def test_layers_file_then_env_then_options(tmp_path: Path) -> None:
    conf = tmp_path / "robot.toml"
    conf.write_text('[bus]\nrobot = "from-file"\nmode = "client"\nport = 8000\n')
    assert bus(file=conf).robot == "from-file"
    assert bus(file=conf, env={"HUGGIEBOT_ROBOT": "from-env"}).robot == "from-env"
    s = bus(file=conf, env={"HUGGIEBOT_ROBOT": "from-env"}, robot="from-option")
    assert s.robot == "from-option"
    assert s.mode == "client" and s.port == 8000
    assert s.connect_endpoints() == ("tcp/127.0.0.1:8000",)


def test_config_file_from_environment(tmp_path: Path) -> None:
    conf = tmp_path / "robot.toml"
    conf.write_text('[log]\nformat = "json"\n')
    source = Source(env={"HUGGIEBOT_CONFIG": str(conf)})
    assert load(LogSettings, "log", source).format == "json"


def test_lists_from_env_and_file(tmp_path: Path) -> None:
    s = bus(env={"HUGGIEBOT_CONNECT": "tcp/10.0.0.2:7447, tcp/10.0.0.3:7447"})
    assert s.connect_endpoints() == ("tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447")
    conf = tmp_path / "c.toml"
    conf.write_text('[bus]\nlisten = ["tcp/0.0.0.0:7447"]\n')
    assert bus(file=conf).listen_endpoints() == ("tcp/0.0.0.0:7447",)


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"HUGGIEBOT_MODE": "bogus"}, r"HUGGIEBOT_MODE='bogus'.*peer, client, router"),
        ({"HUGGIEBOT_ROBOT": "Bad Robot!"}, r"HUGGIEBOT_ROBOT.*robot id 'Bad Robot!' is invalid"),
        ({"HUGGIEBOT_PORT": "99999"}, r"HUGGIEBOT_PORT.*between 1 and 65535"),
        ({"HUGGIEBOT_PORT": "seven"}, r"HUGGIEBOT_PORT.*expected an integer"),
        ({"HUGGIEBOT_CONNECT": "garbage"}, r"HUGGIEBOT_CONNECT.*not a Zenoh endpoint"),
        ({"HUGGIEBOT_LISTEN": "tcp/127.0.0.1"}, r"HUGGIEBOT_LISTEN.*host:port"),
        ({"HUGGIEBOT_LISTEN": "tcp/127.0.0.1:70000"}, r"port of 0-65535"),
        ({"HUGGIEBOT_MULTICAST": "maybe"}, r"HUGGIEBOT_MULTICAST.*true or false"),
        ({"HUGGIEBOT_LEASE_MS": "10"}, r"HUGGIEBOT_LEASE_MS.*between 500"),
        ({"HUGGIEBOT_NO_ROUTER": "panic"}, r"HUGGIEBOT_NO_ROUTER.*retry, exit"),
        ({"HUGGIEBOT_RETRY_S": "nan"}, r"HUGGIEBOT_RETRY_S"),
    ],
)
def test_bad_environment_values_name_the_setting(env: dict[str, str], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        bus(env=env)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[bus]\nmode = 3\n", r"\[bus\] mode.*peer, client, router"),
        ('[bus]\nport = "7447"\n', r"\[bus\] port.*expected an integer"),
        ("[bus]\nport = true\n", r"\[bus\] port.*expected an integer"),
        ('[bus]\nmulticast = "yes"\n', r"\[bus\] multicast.*true or false"),
        ('[bus]\nconnect = "tcp/127.0.0.1:7447"\n', r"\[bus\] connect.*expected a list"),
        ('[bus]\nrobots = "x"\n', r"unknown setting\(s\) \['robots'\]"),
        ("bus = 3\n", r"\[bus\] must be a table"),
        ("[bus\n", r"not valid TOML"),
    ],
)
def test_bad_file_values_name_the_setting(tmp_path: Path, text: str, message: str) -> None:
    conf = tmp_path / "c.toml"
    conf.write_text(text)
    with pytest.raises(ConfigError, match=message):
        bus(file=conf)


def test_missing_config_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        bus(file=tmp_path / "nope.toml")


def test_bad_option_value_is_named() -> None:
    with pytest.raises(ConfigError, match="option --mode='sideways'"):
        bus(mode="sideways")


def test_bad_runtime_and_log_values() -> None:
    with pytest.raises(ConfigError, match="HUGGIEBOT_RUNTIME_INBOX"):
        ServiceSettings.load(Source(env={"HUGGIEBOT_RUNTIME_INBOX": "0"}))
    with pytest.raises(ConfigError, match=r"HUGGIEBOT_LOG_LEVEL.*debug, info"):
        ServiceSettings.load(Source(env={"HUGGIEBOT_LOG_LEVEL": "loud"}))


def test_keys_are_built_for_a_valid_robot_only() -> None:
    keys = Keys("huggie-2")
    assert keys.chest_sample == "huggiebot/huggie-2/chest/sample"
    assert keys.driver_command("left") == "huggiebot/huggie-2/driver/arms/left/command"
    assert keys.alive("sensor") == "huggiebot/huggie-2/alive/sensor"
    assert Keys.fleet().chest_sample == "huggiebot/*/chest/sample"
    for bad in ("", "Huggie", "a/b", "x" * 33, "with space"):
        with pytest.raises(InvalidKeyError):
            Keys(bad)
    with pytest.raises(InvalidKeyError):
        keys.driver_feedback("middle")
    with pytest.raises(InvalidKeyError):
        keys.alive("Bad/Name")


# a service's own section and its options ---------------------------------------------------
@dataclass(frozen=True)
class ProbeSettings:
    rate_hz: float = setting(10.0, "a rate", lo=1)
    fast: bool = setting(False, "a switch")
    source: Literal["bus", "file"] = setting("bus", "a positional choice")
    path: str = setting("", "a positional file")


PROBE_OPTIONS = (
    Option("source", "source", "where from", choices=("bus", "file")),
    Option("file", "path", "the file", metavar="file"),
    Option("--rate", "rate_hz", "a rate, Hz"),
    Option("--fast", "fast", "go fast", const="true"),
)


def _no_faster_than_100(s: ProbeSettings) -> ProbeSettings:
    if s.rate_hz > 100:
        raise ConfigError("[probe] rate_hz must not be above 100")
    return s


PROBE = ServiceSpec("probe", ProbeSettings, PROBE_OPTIONS, check=_no_faster_than_100)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    PROBE.add_options(parser)
    return parser.parse_args(argv)


def test_options_are_the_top_layer_of_their_section() -> None:
    env = {"HUGGIEBOT_PROBE_RATE_HZ": "20", "HUGGIEBOT_PROBE_FAST": "false"}
    assert PROBE.load(parse(), Source(env=env)) == ProbeSettings(rate_hz=20.0)
    given = PROBE.load(parse("file", "x.bag", "--rate", "30", "--fast"), Source(env=env))
    assert given == ProbeSettings(rate_hz=30.0, fast=True, source="file", path="x.bag")


def test_options_declare_the_command_line() -> None:
    parser = argparse.ArgumentParser()
    PROBE.add_options(parser)
    text = parser.format_help()
    assert "{bus,file}" in text and " file " in text and "--rate RATE_HZ" in text
    assert "--fast " in text and "go fast" in text
    with pytest.raises(SystemExit):
        parser.parse_args(["elsewhere"])


def test_a_bad_option_and_a_broken_rule_fail_before_any_service() -> None:
    with pytest.raises(ConfigError, match=r"option --rate-hz='fast'.*expected a number"):
        PROBE.load(parse("--rate", "fast"), Source(env={}))
    with pytest.raises(ConfigError, match="rate_hz must not be above 100"):
        PROBE.start(parse("--rate", "500"), Source(env={}))


def test_start_loads_every_section_sets_up_the_logs_and_makes_the_service(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    logged: list[tuple[str, Any]] = []
    monkeypatch.setattr(service_spec.logs, "setup", lambda name, s: logged.append((name, s)))
    layers = Source(
        env={"HUGGIEBOT_LOG_LEVEL": "debug", "HUGGIEBOT_RUNTIME_INBOX": "8"},
        overrides={"bus": {"robot": "huggie-7"}},
        overrides_are_text=True,
    )
    service, own = PROBE.start(parse("--rate", "42"), layers)
    assert isinstance(service, Service) and service.name == "probe"
    assert service.keys.robot == "huggie-7" and service.settings.runtime.inbox == 8
    assert service.state == "starting" and service.session is None  # not on the bus yet
    assert own == ProbeSettings(rate_hz=42.0)
    assert logged == [("probe", LogSettings(level="debug"))]


def test_a_spec_may_name_another_section() -> None:
    spec = ServiceSpec("probe-b", ProbeSettings, PROBE_OPTIONS, section="probe")
    env = {"HUGGIEBOT_PROBE_RATE_HZ": "12"}
    assert spec.load(parse(), Source(env=env)).rate_hz == 12.0


def _show(env: dict[str, str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    from common.tools import config_show

    code = config_show.run(argparse.Namespace(what="show"), Source(env=env))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_config_show_prints_toml_that_config_reads_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import tomllib

    code, text, _ = _show({"HUGGIEBOT_ROBOT": "lab-7", "HUGGIEBOT_PERCEPTION_STEP": "5"}, capsys)
    assert code == 0 and "None" not in text
    doc = tomllib.loads(text)  # valid TOML: unset settings are comments, not "= None"
    assert doc["bus"]["robot"] == "lab-7" and doc["perception"]["step"] == 5
    path = tmp_path / "shown.toml"
    path.write_text(text)
    assert load(BusSettings, "bus", Source(file=path, env={})).robot == "lab-7"


def test_config_show_exits_2_on_a_bad_value(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _show({"HUGGIEBOT_PERCEPTION_STEP": "many"}, capsys)
    assert code == 2 and "HUGGIEBOT_PERCEPTION_STEP" in err


def test_a_misspelled_variable_is_named_with_the_nearest_setting(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, _, err = _show({"HUGGIEBOT_PERCEPTON_MODEL": "m.onnx", "HUGGIEBOT_CONFIG": ""}, capsys)
    assert code == 0
    assert "HUGGIEBOT_PERCEPTON_MODEL is not a setting" in err
    assert "did you mean HUGGIEBOT_PERCEPTION_MODEL?" in err
    assert "HUGGIEBOT_CONFIG" not in err


def test_a_service_warns_of_a_misspelling_in_its_own_section_only() -> None:
    from common.config import unknown_variables

    @dataclass(frozen=True)
    class Own:
        rate_hz: float = setting(1.0, "a rate")

    env = {
        "HUGGIEBOT_OWN_RATE_HZZ": "2",
        "HUGGIEBOT_OTHER_THING": "1",
        "HUGGIEBOT_OWN_RATE_HZ": "3",
    }
    (warning,) = unknown_variables(env, [(BusSettings, "bus"), (Own, "own")], everything=False)
    assert "HUGGIEBOT_OWN_RATE_HZZ" in warning and "HUGGIEBOT_OWN_RATE_HZ?" in warning
    assert len(unknown_variables(env, [(Own, "own")], everything=True)) == 2
