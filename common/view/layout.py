"""The blueprint the view opens with.

Left, the chest as in the paper's P8/P13 figures (pressure and mic with the true touch drawn
over them in its class colour), the lanes (true, detected and robot gestures, contact,
behavior, arms, user) and the class probabilities; middle, joint torques with the 20 and 40 Nm
release thresholds and joint angles, per arm, as in the paper's appendix plots; right, the arms
in 3D, the depth camera with the attended person's box, and the text log. Every plot and the
lanes share one time axis, so zooming one zooms all.
"""

from __future__ import annotations

import rerun.blueprint as rrb
from rerun.encodings import TimeRange, TimeRangeBoundary

from common.messages import ARMS
from common.view import paths

TIMELINE = "t"
"""Message time: what the plots are drawn against. ``received`` is the other timeline."""


WINDOW_S = 30.0
"""The live view's window: a hug with its invitation and release (the paper's last ~25 s)."""
Span = tuple[float, float]


def time_range(window_s: float, span: Span | None) -> TimeRange:
    """A recording's span (Unix seconds), else the ``window_s`` before the cursor."""
    if span is not None:
        return TimeRange(
            TimeRangeBoundary.absolute(seconds=span[0]), TimeRangeBoundary.absolute(seconds=span[1])
        )
    return TimeRange(
        TimeRangeBoundary.cursor_relative(seconds=-window_s),
        TimeRangeBoundary.cursor_relative(seconds=window_s / 30),
    )


class _Columns:
    def __init__(self, window: TimeRange) -> None:
        self.window = window

    def series(
        self, origin: str, name: str, *extra: str, legend: bool = True
    ) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            origin=origin,
            contents=[f"/{origin}/**", *(f"/{p}/**" for p in extra)],
            name=name,
            axis_x=rrb.TimeAxis(view_range=self.window),
            plot_legend=rrb.PlotLegend(visible=legend),
        )

    def chest(self) -> rrb.Vertical:
        lanes = rrb.StateTimelineView(
            origin=paths.LANES, name="Lanes", time_view=rrb.TimeAxis(view_range=self.window)
        )
        return rrb.Vertical(
            self.series(paths.PRESSURE, "Chest pressure (Pa), true touch in colour", legend=False),
            self.series(paths.MIC, "Microphone (ADC), true touch in colour", legend=False),
            lanes,
            self.series(paths.PROBABILITIES, "Class probabilities", legend=False),
            row_shares=[3, 3, 5, 2],
        )

    def arms(self) -> rrb.Vertical:
        torques = [
            self.series(paths.torques(arm), f"{arm.capitalize()} torques (Nm)", paths.TORQUE_LIMITS)
            for arm in ARMS
        ]
        angles = [
            self.series(paths.angles(arm), f"{arm.capitalize()} angles (°)", legend=False)
            for arm in ARMS
        ]
        return rrb.Vertical(*torques, *angles)


def _scene_column() -> rrb.Vertical:
    arms = rrb.Spatial3DView(
        origin=paths.WORLD,
        name="Arms (forward kinematics)",
        eye_controls=rrb.EyeControls3D(
            position=(1.5, 1.1, 1.9), look_target=(0.3, 0.0, 1.2), eye_up=(0.0, 0.0, 1.0)
        ),
    )
    camera = rrb.Tabs(
        rrb.Spatial2DView(origin=paths.CAMERA, name="Depth and attended person"),
        rrb.Spatial2DView(origin=paths.PREVIEW, name="Vision preview"),
    )
    columns = rrb.TextLogColumns(
        text_log_columns=[
            rrb.encodings.TextLogColumn("EntityPath", visible=False),
            rrb.encodings.TextLogColumn("LogLevel"),
            rrb.encodings.TextLogColumn("Body"),
        ]
    )
    log = rrb.TextLogView(origin=paths.LOG, name="Log", columns=columns)
    return rrb.Vertical(arms, camera, log, row_shares=[3, 3, 3])


def blueprint(window_s: float = WINDOW_S, span: Span | None = None) -> rrb.Blueprint:
    columns = _Columns(time_range(window_s, span))
    return rrb.Blueprint(
        rrb.Horizontal(columns.chest(), columns.arms(), _scene_column(), column_shares=[5, 4, 3]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
        auto_views=False,
    )
