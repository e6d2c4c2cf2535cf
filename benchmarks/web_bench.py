"""Web page figures: a sentence on the bus → the face's mouth opening, a console click → its
answer and the arms' release, and how long each page takes to load and connect.

    uv run python -m benchmarks.web_bench [--sentences N] [--clicks N]

Real processes on a loopback Zenoh bus of their own (a free port, 127.0.0.1 only, no
multicast): ``huggiebot face``, ``huggiebot console`` and ``huggiebot behavior --needed
console``; Debian's Chromium, headless, driven by Playwright. This process puts Speech on
behavior/say (as behavior would) and listens to arms/command (as the arms would).

1. Speech → mouth. From ``time.time()`` just before the Speech put to the first change of the
   page's ``#mouth[data-open]`` above 0.05, taken in the page by a MutationObserver with
   ``performance.timeOrigin + performance.now()`` (the same host clock, checked at the start).
   It covers: the bus hop, the face's espeak-ng render (a process, a WAV file, its envelope),
   the player's start, the WebSocket message, the envelope's own silent lead-in, and the
   page's animation (one rAF frame at 60 Hz, the 20 ms attack smoothing). Split in the page
   at the speech message's arrival (``#mouth[data-speech-id]`` changing). ``Voice().render``
   in this process, for the same texts (after one untimed render), shows espeak-ng's part;
   the lead-in is the rendered envelope's first frame above 0.05. Each sentence is spoken to
   the end (data-speaking false) before the next is put; one untimed sentence first.
2. Console round trip. In the page: from just before ``button.click()`` on release to
   ``#last-reply[data-seq=K]`` (K that request's number), the page → console WebSocket, the
   console's 20 ms request poll, the WizardRequest on the bus, behavior's answer
   (WizardReply) and back; and to the console's "sent" note. This process's subscriber on
   arms/command stamps the ArmCommand release (reason "wizard") with ``time.time()``,
   against the click's in-page stamp. One unmeasured click first.
3. Page load. ``page.goto`` → ``body[data-connected='true']`` (WebSocket open), each try in a
   fresh browser context (empty cache), timed here with perf_counter; and in the page, from
   the navigation's start (performance.now() = 0) to the attribute's change.

One script because the three figures share one set of processes and one browser.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path
from typing import Any

from benchmarks._common import machine, pct
from common.keys import Keys
from common.messages import ArmCommand, Speech
from services.face.voice import FRAME_S, Voice
from tests.helpers.browser import FLAGS
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender
from tests.helpers.procs import Procs, free_port, loopback_env

KEYS = Keys("huggie")  # the services' default robot id
LOADS = 5
OPEN = 0.05  # the mouth counts as open above this
TEXTS = (
    "Can I have a hug, please?",
    "Hello there!",
    "That was a lovely hug.",
    "Shall I squeeze a little tighter?",
    "Goodbye, see you soon.",
)
CLOCK_JS = "() => [performance.timeOrigin + performance.now(), Date.now()]"

ARM_SPEECH_JS = """(threshold) => {
  const wall = () => performance.timeOrigin + performance.now();
  const mouth = document.getElementById("mouth");
  const before = mouth.dataset.speechId || "";
  const r = { arrived: null, opened: null, closed: null, spoke: false };
  window.__bench = r;
  const obs = new MutationObserver(() => {
    const now = wall();
    if (r.arrived === null && (mouth.dataset.speechId || "") !== before) r.arrived = now;
    if (r.arrived === null) return;
    const open = parseFloat(mouth.getAttribute("data-open"));
    if (r.opened === null && open > threshold) r.opened = now;
    const speaking = mouth.getAttribute("data-speaking") === "true";
    if (speaking) r.spoke = true;
    else if (r.spoke) { r.closed = now; obs.disconnect(); }
  });
  obs.observe(mouth, {
    attributes: true, attributeFilter: ["data-open", "data-speaking", "data-speech-id"],
  });
}"""

CLICK_JS = """(k) => new Promise((done, fail) => {
  const wall = () => performance.timeOrigin + performance.now();
  const reply = document.getElementById("last-reply");
  const answers = document.getElementById("answers");
  const button = document.querySelector("button[data-action='release']");
  const r = { t0: null, sent: null, replied: null };
  const finish = () => {
    obs.disconnect();
    clearTimeout(timer);
    done({ ...r, accepted: reply.dataset.accepted, action: reply.dataset.action });
  };
  const obs = new MutationObserver(() => {
    const now = wall();
    const first = answers.firstElementChild;
    if (r.sent === null && first && first.classList.contains("sent")
        && first.textContent.includes("#" + k + " ")) r.sent = now;
    if (r.replied === null && reply.dataset.seq === String(k)) r.replied = now;
    if (r.replied !== null && r.sent !== null) finish();
  });
  obs.observe(reply, { attributes: true, attributeFilter: ["data-seq"] });
  obs.observe(answers, { childList: true });
  const timer = setTimeout(() => { obs.disconnect(); fail(new Error("no reply to #" + k)); },
                           5000);
  r.t0 = wall();
  button.click();
})"""

CONNECTED_INIT_JS = """(() => {
  const mark = () => {
    const b = document.body;
    if (b && b.dataset.connected === "true" && window.__connectedAt === undefined) {
      window.__connectedAt = performance.now();
    }
  };
  new MutationObserver(mark).observe(document, {
    attributes: true, subtree: true, childList: true, attributeFilter: ["data-connected"],
  });
})();"""


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def progress(label: str, i: int, n: int) -> None:
    """On stderr: one line rewritten on a terminal, else a line per quarter of the work."""
    if sys.stderr.isatty():
        print(f"\r  {label} {i}/{n}", end="\n" if i == n else "", file=sys.stderr, flush=True)
    elif i == n or i % max(1, n // 4) == 0:
        print(f"  {label} {i}/{n}", file=sys.stderr, flush=True)


def ms_line(name: str, values_s: list[float], misses: int = 0) -> str:
    ms = [v * 1e3 for v in values_s]
    if not ms:
        return f"  {name:<48} no samples" + (f" ({misses} missed)" if misses else "")
    miss = f"  ({misses} missed)" if misses else ""
    return (
        f"  {name:<48} n={len(ms):>3}  p50 {pct(ms, 50):7.1f}  p90 {pct(ms, 90):7.1f}  "
        f"max {max(ms):7.1f} ms{miss}"
    )


# --------------------------------------------------------------------------- the processes


def start_services(procs: Procs) -> tuple[str, str]:
    face_port, console_port = free_port(), free_port()
    face = procs.huggiebot("face", "--http", f"127.0.0.1:{face_port}", name="face")
    console = procs.huggiebot(
        "console", "--http", f"127.0.0.1:{console_port}", "--operator", "bench", name="console"
    )
    behavior = procs.huggiebot("behavior", "--needed", "console", name="behavior")
    face.wait_for_output("face on http", 30)
    console.wait_for_output("console on http", 30)
    behavior.wait_for_output("every needed service is alive", 30)
    return f"http://127.0.0.1:{face_port}/", f"http://127.0.0.1:{console_port}/"


def clock_offset_ms(page: Any) -> tuple[float, float, float]:
    """The page's wall clock against time.time(): offset, its uncertainty, Date.now()'s gap."""
    best: tuple[float, float, float] | None = None
    for _ in range(5):
        before = time.time()
        wall, date = page.evaluate(CLOCK_JS)
        after = time.time()
        half = (after - before) * 500
        offset = wall - (before + after) * 500
        if best is None or half < best[1]:
            best = (offset, half, wall - date)
    assert best is not None
    return best


# ------------------------------------------------------------------------------------ speech


def render_figures(texts: list[str]) -> tuple[list[float], list[float]]:
    """Voice().render in this process: seconds per render, and the envelope's silent lead-in."""
    voice = Voice()
    warm = voice.render(texts[0] if texts else "Hello.")  # untimed: espeak-ng's files cached
    if warm.wav is not None:
        warm.wav.unlink(missing_ok=True)
    took, lead = [], []
    for text in texts:
        began = time.perf_counter()
        u = voice.render(text)
        took.append(time.perf_counter() - began)
        if u.wav is not None:
            u.wav.unlink(missing_ok=True)
        first = next((i for i, e in enumerate(u.envelope) if e > OPEN), None)
        if first is not None:
            lead.append(first * FRAME_S)
    return took, lead


def say(page: Any, sender: Sender, text: str, timeout_s: float = 15.0) -> dict[str, float]:
    """Put one sentence; the put time and the page's arrival / open / closed stamps (ms)."""
    page.evaluate(ARM_SPEECH_JS, OPEN)
    put = time.time()
    sender.put(KEYS.behavior_say, Speech(seq=sender.next_seq(), t=put, text=text))
    page.wait_for_function(
        "() => window.__bench.closed !== null", timeout=timeout_s * 1000, polling=100
    )
    return {"put": put * 1000, **page.evaluate("() => window.__bench")}


def warm_face(page: Any, sender: Sender) -> None:
    """The first sentence also proves the face hears this sender (discovery takes a moment)."""
    for _ in range(10):
        try:
            say(page, sender, "Hello.", timeout_s=3.0)
            return
        except Exception:
            time.sleep(0.2)
    raise RuntimeError("the face never showed a sentence put on behavior/say")


def speech_figures(browser: Any, url: str, sender: Sender, texts: list[str]) -> dict[str, Any]:
    context = browser.new_context(viewport={"width": 800, "height": 480})
    page = context.new_page()
    try:
        page.goto(url)
        page.wait_for_selector("body[data-connected='true']", timeout=10_000)
        clock = clock_offset_ms(page)
        warm_face(page, sender)
        mouth, arrive, missed = [], [], 0
        for i, text in enumerate(texts, 1):
            try:
                r = say(page, sender, text)
            except Exception:
                missed += 1
                page.wait_for_selector("#mouth[data-speaking='false']", timeout=15_000)
            else:
                if r["opened"] is None:
                    missed += 1
                else:
                    mouth.append((r["opened"] - r["put"]) / 1000)
                arrive.append((r["arrived"] - r["put"]) / 1000)
            progress("sentences", i, len(texts))
            time.sleep(0.1)
        return {"mouth": mouth, "arrive": arrive, "missed": missed, "clock": clock}
    finally:
        context.close()


# ----------------------------------------------------------------------------------- console


def wizard_releases(probe: Probe[ArmCommand]) -> list[tuple[float, ArmCommand]]:
    n = len(probe.arrivals)  # appended last: got[:n] are complete
    pairs = zip(probe.arrivals[:n], probe.got[:n], strict=True)
    return [
        (t, c)
        for t, c in pairs
        if c.kind == "release" and c.params.get("reason") == "wizard" and "retry" not in c.params
    ]


def arrival(probe: Probe[ArmCommand], seen: int, timeout_s: float) -> float | None:
    """time.time() at the arrival of the wizard release after the first ``seen`` ones."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = wizard_releases(probe)
        if len(got) > seen:
            return got[seen][0]
        time.sleep(0.005)
    return None


def console_figures(browser: Any, url: str, port: int, clicks: int) -> dict[str, Any]:
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    page = context.new_page()
    out: dict[str, Any] = {"reply": [], "sent": [], "arms": [], "missed": 0, "refused": 0}
    try:
        with Probe(port, KEYS.arms_command, ArmCommand) as arms:
            page.goto(url)
            page.wait_for_selector("body[data-connected='true']", timeout=10_000)
            page.wait_for_selector("#state[data-state='idle']", timeout=15_000)
            page.wait_for_selector("#bus[data-level='ok']", timeout=10_000)
            time.sleep(0.5)  # the probe's subscription reaches behavior
            for k in range(1, clicks + 2):  # request 1 warms up and is not counted
                before = len(wizard_releases(arms))
                try:
                    r = page.evaluate(CLICK_JS, k)
                except Exception:
                    out["missed"] += k > 1
                    progress("clicks", max(k - 1, 0), clicks)
                    continue
                arrived = arrival(arms, before, 5.0)
                if k == 1:
                    continue
                if r["accepted"] != "true" or r["action"] != "release":
                    out["refused"] += 1
                out["reply"].append((r["replied"] - r["t0"]) / 1000)
                out["sent"].append((r["sent"] - r["t0"]) / 1000)
                if arrived is None:
                    out["missed"] += 1
                else:
                    out["arms"].append(arrived - r["t0"] / 1000)
                progress("clicks", k - 1, clicks)
                time.sleep(0.05)
    finally:
        context.close()
    return out


# -------------------------------------------------------------------------------- page load


def load_figures(browser: Any, url: str, tries: int) -> tuple[list[float], list[float]]:
    outside, inside = [], []
    for _ in range(tries):
        context = browser.new_context(viewport={"width": 1280, "height": 800})
        context.add_init_script(CONNECTED_INIT_JS)
        page = context.new_page()
        try:
            began = time.perf_counter()
            page.goto(url)
            page.wait_for_selector("body[data-connected='true']", timeout=10_000)
            outside.append(time.perf_counter() - began)
            at = page.evaluate("() => window.__connectedAt")
            if at is not None:
                inside.append(at / 1000)
        finally:
            context.close()
    return outside, inside


# -------------------------------------------------------------------------------------- main


def main() -> int:
    parser = argparse.ArgumentParser(
        description="The face's and the console's latencies in a real Chromium, real services "
        "on a loopback bus: Speech → mouth open, console click → reply and arm release, page "
        "load → connected.",
        epilog="Needs Debian's chromium (apt-get install chromium) and, for a real voice, "
        "espeak-ng.",
    )
    parser.add_argument(
        "--sentences", type=int, default=20, help="sentences spoken, timed to the mouth (20)"
    )
    parser.add_argument("--clicks", type=int, default=30, help="release clicks on the console (30)")
    args = parser.parse_args()
    path = chromium_path()
    if path is None:
        print(
            "web_bench: skipped, no chromium installed (apt-get install chromium)", file=sys.stderr
        )
        return 2
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("web_bench: skipped, playwright is not installed (uv sync)", file=sys.stderr)
        return 2

    probe_voice = Voice()
    voice = f"espeak-ng {probe_voice.program}" if probe_voice.renders else "estimate (no espeak-ng)"
    texts = [TEXTS[i % len(TEXTS)] for i in range(args.sentences)]
    print(f"machine: {machine()}")
    print(
        f"eclipse-zenoh {version('eclipse-zenoh')}, peer mode, 127.0.0.1; playwright "
        f"{version('playwright')}, {path} (headless); voice: "
        f"{voice}, audio player: {probe_voice.player or 'none (the face speaks silently)'}"
    )
    render_s, lead_s = render_figures(texts)

    bus_port = free_port()
    with tempfile.TemporaryDirectory(prefix="web-bench-") as tmp:
        procs = Procs(Path(tmp), loopback_env(bus_port))
        try:
            started = time.perf_counter()
            face_url, console_url = start_services(procs)
            print(
                f"face, console, behavior started in {time.perf_counter() - started:.1f} s",
                file=sys.stderr,
            )
            with sync_playwright() as p, Sender(bus_port) as sender:
                browser = p.chromium.launch(executable_path=path, headless=True, args=list(FLAGS))
                try:
                    speech = speech_figures(browser, face_url, sender, texts)
                    console = console_figures(browser, console_url, bus_port, args.clicks)
                    loads = {
                        "face": load_figures(browser, face_url, LOADS),
                        "console": load_figures(browser, console_url, LOADS),
                    }
                finally:
                    browser.close()
        finally:
            procs.stop_all()

    offset, half, date_gap = speech["clock"]
    print(
        f"page clock (timeOrigin + performance.now()) − time.time(): {offset:+.2f} ± {half:.2f} "
        f"ms; − Date.now(): {date_gap:+.2f} ms"
    )
    print()
    print(f"1. Speech put on behavior/say → the face's mouth open (data-open > {OPEN})")
    print("   whole path: bus, espeak-ng render, WebSocket, the sound's silent lead-in, animation")
    print(ms_line("put → mouth open", speech["mouth"], speech["missed"]))
    print(ms_line("put → speech message in the page", speech["arrive"]))
    print("   espeak-ng's part, Voice().render in this process, same texts:")
    print(ms_line("Voice().render(text)", render_s))
    print(ms_line("envelope's lead-in before the first sound", lead_s))
    print()
    print("2. Console: click on release → answer (page → console → bus → behavior → back)")
    print("   in-page times; the console polls its page requests every 20 ms")
    print(ms_line("click → 'sent' note from the console", console["sent"]))
    print(ms_line("click → #last-reply[data-seq=K]", console["reply"]))
    print(ms_line("click → ArmCommand release at a subscriber", console["arms"], console["missed"]))
    if console["refused"]:
        print(f"   {console['refused']} replies were not 'release accepted'")
    print()
    print(f"3. Page load: page.goto → body[data-connected='true'], fresh context, {LOADS} tries")
    for name, (outside, inside) in loads.items():
        print(ms_line(f"{name}: goto → connected (Playwright side)", outside))
        print(ms_line(f"{name}: navigation start → connected (in page)", inside))
    print()

    def p50(values: list[float]) -> str:
        return f"{pct(values, 50) * 1e3:.0f}"

    print(
        "summary (p50 ms) | speech→mouth "
        + p50(speech["mouth"])
        + " | render "
        + p50(render_s)
        + " | click→reply "
        + p50(console["reply"])
        + " | click→arms "
        + p50(console["arms"])
        + " | load face "
        + p50(loads["face"][0])
        + " | load console "
        + p50(loads["console"][0])
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
