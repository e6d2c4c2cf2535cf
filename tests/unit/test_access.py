"""The access table: one declaration, checked against the key map, and the rules made of it."""

from __future__ import annotations

import inspect

import pytest

from common import access
from common.keys import ROOT, Keys
from common.messages import ARMS

pytestmark = pytest.mark.unit

ROBOT = "huggie"
KEYS = Keys(ROBOT)


def _key_map() -> set[str]:
    """Every concrete key the key map can make for our robot's identities."""
    keys: set[str] = set()
    for name, member in inspect.getmembers(Keys):
        if isinstance(member, property) and name != "all":
            keys.add(getattr(KEYS, name))
    for arm in ARMS:
        keys |= {KEYS.driver_feedback(arm), KEYS.driver_command(arm)}
    for service in access.SERVICES:
        keys |= {KEYS.status(service), KEYS.alive(service)}
    keys |= {KEYS.heartbeat(access.BEHAVIOR), KEYS.heartbeat(access.PERCEPTION)}
    return {k.removeprefix(f"{ROOT}/{ROBOT}/") for k in keys}


def test_the_declaration_covers_the_key_map_exactly() -> None:
    declared = [r.key for r in access.ROUTES]
    assert len(declared) == len(set(declared)), "a key is declared twice"
    assert set(declared) == _key_map()


def test_every_key_has_a_publisher_and_a_reader_that_are_known_identities() -> None:
    known = set(access.IDENTITIES) | {access.EVERYONE}
    for r in access.ROUTES:
        assert r.publishers and r.readers, r
        assert set(r.publishers) | set(r.readers) <= known, r


def test_who_may_move_the_arms() -> None:
    def putters(key: str) -> set[str]:
        return {i for i in access.IDENTITIES if access.may_put(i, ROBOT, key)}

    assert putters(KEYS.arms_command) == {"behavior"}
    # the e-stop's reset: a person's act, from the console or the operator's command line
    assert putters(KEYS.arms_operator) == {"console", "operator"}
    assert putters(KEYS.heartbeat("behavior")) == {"behavior"}
    for arm in ARMS:
        assert putters(KEYS.driver_command(arm)) == {"arms"}
        assert putters(KEYS.driver_feedback(arm)) == {"arms-sim"}
    assert putters(KEYS.chest_sample) == putters(KEYS.chest_status) == {"sensor"}
    assert putters(KEYS.behavior_wizard) == {"wizard", "console"}
    assert not access.may_put("behavior", ROBOT, "huggiebot/other-robot/arms/command")
    assert not access.may_put("observer", ROBOT, KEYS.arms_command)


def _rules(identity: str) -> dict[str, dict[str, object]]:
    acl = access.zenoh_acl(ROBOT)
    policy = next(p for p in acl["policies"] if p["subjects"] == [identity])
    by_id = {r["id"]: r for r in acl["rules"]}
    return {rule_id: by_id[rule_id] for rule_id in policy["rules"]}


def test_the_zenoh_table_denies_by_default_and_allows_only_declared_puts() -> None:
    acl = access.zenoh_acl(ROBOT)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    subjects = {s["id"]: s["cert_common_names"] for s in acl["subjects"]}
    assert subjects == {i: [i] for i in access.IDENTITIES if i != access.ROUTER}
    for identity in subjects:
        ingress_puts = [
            k
            for r in _rules(identity).values()
            if r["flows"] == ["ingress"] and "put" in r["messages"]  # type: ignore[operator]
            for k in r["key_exprs"]  # type: ignore[attr-defined]
        ]
        expected = [
            f"{ROOT}/{ROBOT}/{k}"
            for k in access.published_by(identity)
            if not k.startswith("alive/")
        ]
        assert sorted(ingress_puts) == sorted(expected), identity
        for r in _rules(identity).values():
            assert r["permission"] == "allow"


def test_readers_receive_only_what_they_read() -> None:
    egress = {
        k
        for r in _rules("arms").values()
        if r["flows"] == ["egress"] and r["messages"] == ["put"]
        for k in r["key_exprs"]  # type: ignore[attr-defined]
    }
    assert egress == {
        f"{ROOT}/{ROBOT}/{k}"
        for k in (
            "arms/command",
            "arms/operator",
            "heartbeat/behavior",
            *(f"driver/arms/{a}/feedback" for a in ARMS),
        )
    }
    observer = _rules("observer")
    assert observer["observer-read"]["key_exprs"] == [f"{ROOT}/{ROBOT}/**"]
    assert not any("put" in r["messages"] and r["flows"] == ["ingress"] for r in observer.values())  # type: ignore[operator]


def test_the_table_for_people_lists_every_key() -> None:
    text = access.table()
    for r in access.ROUTES:
        assert f"`{r.key}`" in text
