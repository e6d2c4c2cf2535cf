"""The face and the operator's console in a real browser, against real services on a real bus.

Chromium (Debian's) is driven by Playwright; the face, the console and behavior are real
processes on a loopback Zenoh bus of their own; the test publishes what behavior and vision
would (for the face) and watches what behavior sends the arms (for the console). For the
console's emergency stop and reset, the test is the arms: it watches arms/operator and answers
on arms/event.
"""

from __future__ import annotations

import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import pytest

from common.keys import Keys
from common.messages import (
    ArmCommand,
    ArmEvent,
    BehaviorState,
    Speech,
    UserObservation,
    WizardRequest,
)
from services.face.voice import FRAME_S, Voice
from tests.helpers.browser import chromium, sample, watch_console
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender
from tests.helpers.procs import Procs, free_port, wait_until
from tests.helpers.sample_messages import sample_message

pytestmark = pytest.mark.service

KEYS = Keys("huggie")
SENTENCE = "Can I have a hug, please?"


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with chromium() as b:
        yield b


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 800, "height": 480})
    yield context.new_page()
    context.close()


def start_face(procs: Procs) -> str:
    port = free_port()
    procs.huggiebot("face", "--http", f"127.0.0.1:{port}", name="face").wait_for_output(
        "face on http", 20
    )
    return f"http://127.0.0.1:{port}/"


def state(sender: Sender, name: str) -> None:
    sender.put(
        KEYS.behavior_state,
        BehaviorState(seq=sender.next_seq(), t=time.time(), state=name, reason="test"),
    )


def open_page(page: Any, url: str) -> Any:
    console = watch_console(page)
    page.goto(url)
    page.wait_for_selector("body[data-connected='true']", timeout=10_000)
    return console


def test_the_face_loads_cleanly_and_its_expression_follows_the_behavior_state(
    procs: Procs, page: Any, bus_port: int
) -> None:
    url = start_face(procs)
    with Sender(bus_port) as sender:
        console = open_page(page, url)
        face = page.locator("#face")
        assert face.get_attribute("data-expression") == "fault"  # no behavior heard yet
        for behavior_state, expression in [
            ("idle", "idle"),
            ("inviting", "inviting"),
            ("closing", "hugging"),
            ("squeezing", "hugging"),
            ("releasing", "releasing"),
            ("fault", "fault"),
            ("idle", "idle"),
        ]:
            state(sender, behavior_state)
            page.wait_for_selector(f"#face[data-expression='{expression}']", timeout=5_000)
            assert page.locator("#notice").is_hidden()
    assert console.problems() == []


def test_a_latched_emergency_stop_shows_on_the_face_in_words(
    procs: Procs, page: Any, bus_port: int
) -> None:
    url = start_face(procs)
    with Sender(bus_port) as sender:
        console = open_page(page, url)
        state(sender, "stopped")
        page.wait_for_selector("#face[data-expression='fault']", timeout=5_000)
        notice = page.wait_for_selector("#notice", state="visible", timeout=5_000)
        assert notice.inner_text() == "emergency stop — an operator must reset"
        box = notice.bounding_box()
        assert box is not None and box["y"] >= 0 and box["y"] + box["height"] <= 480
        assert box["height"] >= 20 and box["width"] <= 800  # large, and inside the screen
        state(sender, "idle")  # reset: the words go with the stop
        page.wait_for_selector("#face[data-expression='idle']", timeout=5_000)
        page.wait_for_selector("#notice", state="hidden", timeout=5_000)
    assert console.problems() == []


def test_pages_opened_after_behaviors_last_change_show_its_state_from_its_status(
    procs: Procs, browser: Any, bus_port: int
) -> None:
    """Behavior publishes its state only on a change; a page started later learns it from
    behavior's status (every second), until a state message comes."""
    face_url = start_face(procs)
    console_url, _ = start_console(procs)
    status = sample_message("status/behavior", 1, time.time(), detail={"phase": "inviting"})
    context = browser.new_context()
    try:
        face, console = context.new_page(), context.new_page()
        problems = [open_page(face, face_url), open_page(console, console_url)]
        with Sender(bus_port) as sender:

            def both_show(face_expression: str, console_state: str) -> bool:
                sender.put(KEYS.status("behavior"), status)  # as behavior does, every period
                return (
                    face.locator("#face").get_attribute("data-expression") == face_expression
                    and console.locator("#state").get_attribute("data-state") == console_state
                )

            wait_until(lambda: both_show("inviting", "inviting"), 10, poll=0.2)
            state(sender, "hugging")  # a state message wins, and an older status no longer counts
            sender.put(KEYS.status("behavior"), status)
            face.wait_for_selector("#face[data-expression='hugging']", timeout=5_000)
            console.wait_for_selector("#state[data-state='hugging']", timeout=5_000)
            time.sleep(0.5)
            assert face.locator("#face").get_attribute("data-expression") == "hugging"
            assert console.locator("#state").get_attribute("data-state") == "hugging"
    finally:
        context.close()
    assert [p.problems() for p in problems] == [[], []]


def test_the_mouth_moves_while_a_sentence_is_spoken_and_is_still_otherwise(
    procs: Procs, page: Any, bus_port: int, tmp_path: Any
) -> None:
    url = start_face(procs)
    with Sender(bus_port) as sender:
        console = open_page(page, url)
        still_before = sample(page, "#mouth", "data-open", 500)
        assert {v for _, v in still_before} == {"0.000"}

        sender.put(KEYS.behavior_say, Speech(seq=1, t=time.time(), text=SENTENCE))
        page.wait_for_selector("#mouth[data-speaking='true']", timeout=10_000)
        spoken = Voice().render(SENTENCE)  # what the face rendered: the same synthesiser
        if spoken.wav is not None:
            spoken.wav.unlink()
        speaking = sample(page, "#mouth", "data-open", int(spoken.duration_s * 1000) + 600)
        page.wait_for_selector("#mouth[data-speaking='false']", timeout=5_000)
        still_after = sample(page, "#mouth", "data-open", 600)

    openings = [float(v) for _, v in speaking]
    assert max(openings) > 0.3 and len(set(openings)) >= 10  # it moves, and not in two steps
    # the mouth is open about as long as the sound is loud (it follows the played envelope)
    voiced_s = sum(FRAME_S for e in spoken.envelope if e > 0.2)
    open_s = sum(0.02 for o in openings if o > 0.1)
    assert 0.5 * voiced_s <= open_s <= 1.6 * voiced_s + 0.2, (voiced_s, open_s)
    assert {v for _, v in still_after} == {"0.000"}
    assert console.problems() == []


def test_the_eyes_turn_toward_the_user(procs: Procs, page: Any, bus_port: int) -> None:
    url = start_face(procs)

    def user(x: int) -> UserObservation:
        seen: UserObservation = sample_message(
            "vision/user", 1, time.time(), bbox=(x, 80, 200, 500)
        )
        return seen

    with Sender(bus_port) as sender:
        console = open_page(page, url)

        def gaze_x() -> float:
            return float(page.locator("#face").get_attribute("data-gaze-x"))

        sender.put(KEYS.vision_user, user(1000))  # the camera's right: the viewer's left
        wait_until(lambda: gaze_x() < -0.3, 5)
        sender.put(KEYS.vision_user, user(80))
        wait_until(lambda: gaze_x() > 0.3, 5)
    assert console.problems() == []


# ------------------------------------------------------------------------------------ console


def start_console(procs: Procs, *args: str) -> tuple[str, Any]:
    port = free_port()
    proc = procs.huggiebot("console", "--http", f"127.0.0.1:{port}", *args, name="console")
    proc.wait_for_output("console on http", 20)
    return f"http://127.0.0.1:{port}/", proc


def test_the_console_sends_requests_that_behavior_answers_over_the_bus(
    procs: Procs, page: Any, bus_port: int
) -> None:
    url, _ = start_console(procs, "--operator", "ana")
    behavior = procs.huggiebot("behavior", "--wizard", "--needed", "console", name="behavior")
    behavior.wait_for_output("every needed service is alive", 20)
    with Probe(bus_port, KEYS.arms_command, ArmCommand) as arms:
        console = open_page(page, url)
        page.wait_for_selector("#state[data-state='idle']", timeout=10_000)

        page.click("button[data-action='rub']")  # not in a hug: refused, and why
        page.wait_for_selector(
            "#last-reply[data-accepted='false'][data-action='rub']", timeout=5_000
        )
        assert "not in a hug (state idle)" in page.inner_text("#last-reply")
        behavior.wait_for_output("wizard request rub refused: not in a hug", 5)

        page.click("button[data-action='release']")  # always carried out
        page.wait_for_selector(
            "#last-reply[data-accepted='true'][data-action='release']", timeout=5_000
        )
        behavior.wait_for_output("wizard request release from ana", 5)
        wait_until(lambda: [c for c in arms.snapshot() if c.kind == "release"], 5)
        released = [c for c in arms.snapshot() if c.kind == "release"]
        assert released[0].params["reason"] == "wizard"

        page.keyboard.press("x")  # the release key sends another one
        wait_until(lambda: len([c for c in arms.snapshot() if c.kind == "release"]) >= 2, 5)
    assert console.problems() == []


def test_a_release_from_the_console_works_in_autonomous_mode_too(
    procs: Procs, page: Any, bus_port: int
) -> None:
    url, _ = start_console(procs)
    behavior = procs.huggiebot("behavior", "--needed", "console", name="behavior")
    behavior.wait_for_output("every needed service is alive", 20)
    with Probe(bus_port, KEYS.arms_command, ArmCommand) as arms:
        console = open_page(page, url)
        page.wait_for_selector("#state[data-state='idle']", timeout=10_000)
        page.keyboard.press("p")
        page.wait_for_selector(
            "#last-reply[data-accepted='false'][data-action='pat']", timeout=5_000
        )
        assert "wizard mode is off" in page.inner_text("#last-reply")
        page.keyboard.press("x")
        page.wait_for_selector(
            "#last-reply[data-accepted='true'][data-action='release']", timeout=5_000
        )
        wait_until(lambda: [c for c in arms.snapshot() if c.kind == "release"], 5)
    assert console.problems() == []


def test_the_console_says_when_no_behavior_listens(procs: Procs, page: Any) -> None:
    url, _ = start_console(procs)
    console = open_page(page, url)
    page.click("button[data-action='release']")
    page.wait_for_selector("#last-reply[data-accepted='false']", timeout=5_000)
    assert "no behavior service is running" in page.inner_text("#last-reply")
    assert console.problems() == []


DOUBLE_CLICK_ON_RESET = """() => {
  document.querySelector("#arms-reset").click();
  document.querySelector("#arms-reset-confirm").click();
}"""


def arms_answer(sender: Sender, to: ArmCommand, kind: str, **detail: str | bool) -> None:
    """What the arms say about the command ``to`` on arms/event (the test stands in for them)."""
    sender.put(
        KEYS.arms_event,
        ArmEvent(seq=sender.next_seq(), t=time.time(), command_id=to.id, kind=kind, detail=detail),
    )


def test_the_console_stops_the_arms_and_resets_them_only_when_confirmed(
    procs: Procs, page: Any, bus_port: int
) -> None:
    url, _ = start_console(procs)
    with (
        Sender(bus_port) as sender,
        Probe(bus_port, KEYS.arms_operator, ArmCommand) as arms,
        Probe(bus_port, KEYS.behavior_wizard, WizardRequest) as wizard,
    ):
        console = open_page(page, url)
        state(sender, "embraced")
        page.wait_for_selector("#state[data-state='embraced']", timeout=10_000)
        assert page.locator("#estop-banner").is_hidden()

        page.click("#arms-estop")  # one press, no question asked
        [estop] = wait_until(arms.snapshot, 5)
        assert (estop.kind, estop.sender, estop.params) == ("estop", "console", {})
        page.wait_for_selector(f"#arms-answer[data-id='{estop.id}']", timeout=5_000)
        arms_answer(sender, estop, "accepted", command="estop")
        arms_answer(sender, estop, "stopped", by="console", was="embraced")
        page.wait_for_selector(
            f"#arms-answer[data-id='{estop.id}'][data-event='stopped']", timeout=5_000
        )
        assert "the arms stopped" in page.inner_text("#arms-answer")

        state(sender, "stopped")  # behavior's latch
        banner = page.wait_for_selector("#estop-banner", state="visible", timeout=5_000)
        assert "emergency stop — an operator must reset" in banner.inner_text()

        page.click("#arms-reset")  # the first act only asks
        page.wait_for_selector("#reset-confirm", state="visible", timeout=5_000)
        page.click("#arms-reset-cancel")
        page.wait_for_selector("#reset-confirm", state="hidden", timeout=5_000)
        page.evaluate(DOUBLE_CLICK_ON_RESET)  # the second click lands on the confirmation
        assert page.locator("#reset-confirm").is_visible()  # and is no answer to it
        page.click("#arms-reset-cancel")
        page.focus("#arms-reset")
        page.keyboard.press("Enter")  # stray keys: the first asks, the second finds no button
        page.keyboard.press("Enter")
        page.wait_for_selector("#reset-confirm", state="visible", timeout=5_000)
        page.click("#arms-reset-cancel")
        time.sleep(1.0)
        assert [c.kind for c in arms.snapshot()] == ["estop"]

        page.click("#arms-reset")
        page.click("#arms-reset-confirm", timeout=5_000)  # waits until it can be pressed
        wait_until(lambda: len(arms.snapshot()) >= 2, 5)
        time.sleep(0.5)
        [_, reset] = arms.snapshot()  # exactly one reset
        assert (reset.kind, reset.sender, reset.params) == ("reset", "console", {})
        assert reset.seq > estop.seq and reset.id != estop.id
        page.wait_for_selector(f"#arms-answer[data-id='{reset.id}']", timeout=5_000)
        arms_answer(sender, reset, "accepted", command="reset")
        arms_answer(sender, reset, "reset", by="console", phase="stopped", latched=True)
        page.wait_for_selector(
            f"#arms-answer[data-id='{reset.id}'][data-event='reset'][data-final='true']",
            timeout=5_000,
        )
        assert "the emergency stop is over" in page.inner_text("#arms-answer")

        state(sender, "idle")  # behavior after the reset
        page.wait_for_selector("#estop-banner", state="hidden", timeout=5_000)
        assert wizard.snapshot() == []  # neither went through behavior
    assert console.problems() == []


def test_the_console_shows_a_refused_reset_and_an_unanswered_stop(
    procs: Procs, page: Any, bus_port: int
) -> None:
    url, _ = start_console(procs)
    with Sender(bus_port) as sender, Probe(bus_port, KEYS.arms_operator, ArmCommand) as arms:
        console = open_page(page, url)
        page.click("#arms-estop")  # no arms on this bus
        [estop] = wait_until(arms.snapshot, 5)
        page.wait_for_selector(
            f"#arms-answer[data-id='{estop.id}'][data-event='unanswered']", timeout=5_000
        )
        assert "no answer from the arms" in page.inner_text("#arms-answer")

        state(sender, "stopped")
        page.click("#arms-reset")
        page.click("#arms-reset-confirm", timeout=5_000)
        wait_until(lambda: len(arms.snapshot()) >= 2, 5)
        reset = arms.snapshot()[1]
        arms_answer(sender, reset, "refused", reason="'console' may not reset the arms")
        page.wait_for_selector(
            f"#arms-answer[data-id='{reset.id}'][data-event='refused']", timeout=5_000
        )
        assert "reset refused by the arms: 'console' may not reset" in page.inner_text(
            "#arms-answer"
        )
        assert page.locator("#estop-banner").is_visible()  # still latched
    assert console.problems() == []


def test_a_console_with_a_token_refuses_pages_without_it(procs: Procs, page: Any) -> None:
    url, _ = start_console(procs, "--token", "s3cret")
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(url, timeout=5)
    assert refused.value.code == 403
    console = open_page(page, f"{url}?token=s3cret")  # the page passes it to its WebSocket
    page.click("button[data-action='release']")
    page.wait_for_selector("#last-reply", timeout=5_000)
    assert console.problems() == []


def test_the_console_is_not_served_beyond_loopback_without_a_token(procs: Procs) -> None:
    proc = procs.huggiebot("console", "--http", "0.0.0.0:8471", name="console")
    assert proc.popen.wait(timeout=30) == 2
    assert "give it a token" in proc.stderr()
