"""What ``huggiebot sim`` tells its user: a summary line every few seconds, and how it ended.

The line is made from what the services themselves say on the bus (the sensor's status, the
behavior's state, the gesture felt, every service's status), so it shows the robot as any
listener would see it, and the visitor's stage from the story:

    55 s | visitor: hugging | robot: robot_gesture | chest 44.7 Hz | felt: rub | up: arms,...

At the end: how many visitors came and how many hugs there were, where the logs are, and the
recording, if one was made (the event lines and the end summary with its numbers are
``sim/narration.py``'s).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from common.messages import BehaviorState, GestureEstimate, SensorStatus, ServiceStatus
from common.runtime import Service
from sim.world import Story

log = logging.getLogger("huggiebot.sim")


@dataclass
class Dashboard:
    sensor: SensorStatus | None = None
    behavior: BehaviorState | None = None
    gesture: str = "-"
    services: dict[str, ServiceStatus] = field(default_factory=dict)

    def line(self, elapsed: float, story: Story | None) -> str:
        parts = [f"{elapsed:5.0f} s"]
        if story is not None:
            parts.append(f"visitor: {story.stage.value}")
        if self.behavior is not None:
            parts.append(f"robot: {self.behavior.state}")
        if self.sensor is not None:
            low = " LOW" if self.sensor.rate_low else " HIGH" if self.sensor.rate_high else ""
            parts.append(f"chest {self.sensor.rate_hz:4.1f} Hz{low}")
        else:
            parts.append("chest: -")
        parts.append(f"felt: {self.gesture}")
        running = sorted(n for n, s in self.services.items() if s.state == "running")
        parts.append(f"up: {','.join(running) or '-'}")
        return " | ".join(parts)


def watch(service: Service) -> Dashboard:
    """The summary line's state, kept up to date from the bus."""
    dash = Dashboard()
    keys = service.keys
    service.subscribe(keys.chest_status, SensorStatus, lambda m, _k: setattr(dash, "sensor", m))
    service.subscribe(
        keys.behavior_state, BehaviorState, lambda m, _k: setattr(dash, "behavior", m)
    )
    service.subscribe(
        keys.perception_gesture, GestureEstimate, lambda m, _k: setattr(dash, "gesture", m.label)
    )
    service.subscribe(
        keys.status("*"), ServiceStatus, lambda m, _k: dash.services.__setitem__(m.service, m)
    )
    return dash


def report_end(story: Story, where: str) -> None:
    log.info(
        "simulation stopped after %d visitor(s) and %d hug(s); %s",
        story.visitors,
        story.hugs,
        where,
    )


def report_recording(path: Path) -> None:
    if path.exists():
        log.info(
            "recording: %s (%.1f MB); 'huggiebot export %s OUT/' makes it a corpus",
            path,
            path.stat().st_size / 1e6,
            path,
        )
    else:
        log.error("no recording at %s: see the recorder's log", path)
