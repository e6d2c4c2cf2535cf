"""A service on the real runtime for the fault tests: one handler of each kind, a safe action.

Run as ``python -m tests.helpers.fault_service``. It handles ChestSamples (non-critical; a
sample with ``mic == BAD_MIC`` makes the handler raise) and ArmCommands (critical; the command
id ``BOOM`` makes it raise, any other is acknowledged with an ArmEvent "accepted" on a critical
publisher). A "hardware" thread calls ``failpoint`` every 10 ms. Its status detail counts the
samples handled and gives the last one's ``mic``. The safe action prints
``SAFE ACTION: <reason>`` and publishes an ArmEvent "fault" carrying the reason.
"""

from __future__ import annotations

import sys
import threading
import time

from common import logs
from common.messages import ArmCommand, ArmEvent, ChestSample
from common.runtime import Service, ServiceSettings

NAME = "faulty"
BAD_MIC = 666
BOOM = "boom"


def main() -> int:
    settings = ServiceSettings.load()
    logs.setup(NAME, settings.log)
    service = Service(NAME, settings)
    events = service.publisher(service.keys.arms_event, ArmEvent, critical=True)
    handled = 0
    last_mic = -1

    def on_sample(msg: ChestSample, _key: str) -> None:
        nonlocal handled, last_mic
        if msg.mic == BAD_MIC:
            raise ValueError(f"sample {msg.seq} is the bad one")
        handled += 1
        last_mic = msg.mic

    def on_command(cmd: ArmCommand, _key: str) -> None:
        if cmd.id == BOOM:
            raise RuntimeError("command handler bug")
        event = ArmEvent(
            seq=events.next_seq(), t=time.time(), command_id=cmd.id, kind="accepted", detail={}
        )
        events.put(event)

    def hardware(stop: threading.Event) -> None:
        while not stop.wait(0.01):
            service.failpoint("hardware loop")

    def safe_action(reason: str) -> None:
        print(f"SAFE ACTION: {reason}", flush=True)
        events.put(
            ArmEvent(
                seq=events.next_seq(),
                t=time.time(),
                command_id="",
                kind="fault",
                detail={"reason": reason[:256]},
            )
        )

    service.subscribe(service.keys.chest_sample, ChestSample, on_sample)
    service.subscribe(service.keys.arms_command, ArmCommand, on_command, critical=True)
    service.thread(hardware, name="hardware")
    service.on_failure(safe_action)
    service.status_detail = lambda: {"handled": handled, "last_mic": last_mic}
    return service.run()


if __name__ == "__main__":
    sys.exit(main())
