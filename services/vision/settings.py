"""Every setting of the vision service (section ``[vision]``, env ``HUGGIEBOT_VISION_<FIELD>``),
and the command-line options that set them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from common.config import setting
from common.options import Option


@dataclass(frozen=True)
class VisionSettings:
    # where frames come from
    source: Literal["bus", "realsense", "bag"] = setting(
        "bus", "camera/depth on the bus, a live RealSense, or a RealSense recording"
    )
    bag_file: str = setting("", "RealSense recording to play (.db3, or a legacy .bag)")
    real_time: bool = setting(True, "play a recording at its own pace (false: as fast as read)")
    loop: bool = setting(False, "play a recording again when it ends (false: stop the service)")
    serial: str = setting("", "serial number of the RealSense to open (empty: the first one)")
    width: int = setting(1280, "RealSense depth stream width", lo=16, hi=4096)
    height: int = setting(720, "RealSense depth stream height", lo=16, hi=4096)
    fps: int = setting(30, "RealSense depth stream rate", lo=1, hi=300)
    # the camera and Eq. 1
    camera_height_m: float = setting(1.73, "h_c: camera height above the floor", lo=0.2, hi=3.0)
    alpha: float | None = setting(
        None,
        "α of Eq. 1; none derives (image height − ½ − c_y)/f_y from each frame (0.5518 for the "
        "paper's camera)",
        lo=0.0,
        hi=2.0,
    )
    height_samples: int = setting(5, "height = mean of this many successive estimates", lo=1)
    head_depth_offset_m: float = setting(
        0.05, "added to the head's median visible depth to reach the plane of its crown", lo=0
    )
    # segmentation
    downsample: int = setting(4, "segment on every n-th pixel of every n-th row", lo=1, hi=16)
    min_depth_m: float = setting(0.3, "nearest depth considered", lo=0.0, hi=20.0)
    max_depth_m: float = setting(4.5, "farthest depth considered (people beyond are ignored)")
    floor_margin_m: float = setting(0.10, "points lower than this above the floor are floor")
    edge_jump_m: float = setting(0.15, "a depth step above this separates two objects", lo=0.01)
    min_width_m: float = setting(0.08, "narrowest person blob (a head only, up close)", lo=0.0)
    max_width_m: float = setting(1.6, "widest person blob", lo=0.1)
    min_top_m: float = setting(0.9, "a person's highest point is at least this high", lo=0.0)
    max_top_m: float = setting(2.4, "and at most this high", lo=0.5)
    min_area_m2: float = setting(0.008, "smallest visible person area", lo=0.0)
    background: bool = setting(False, "learn a static background and ignore it")
    background_margin_m: float = setting(0.25, "closer than the background by this is foreground")
    background_rate: float = setting(0.05, "background learning rate per frame", lo=0.0, hi=1.0)
    # tracking and attention
    track_gate_m: float = setting(0.6, "farthest a person moves between frames", lo=0.05)
    track_timeout_s: float = setting(0.6, "a track unseen this long is gone", lo=0.0)
    confirm_frames: int = setting(2, "frames before a new track counts", lo=1)
    paper_mode: bool = setting(
        False,
        "v3.0's rules, for comparison: attention within central_half_width_m of the axis, "
        "approaching = speed above approach_speed_mps for approach_frames frames, no passer or "
        "occlusion rules",
    )
    central_half_width_m: float = setting(
        1.0, "paper_mode: attend only to people within this of the optical axis", lo=0.0
    )
    attention_half_angle_deg: float = setting(
        35.0,
        "attend to people within this angle of the optical axis (the image's half-width is "
        "44.5°; 30° at 2.5 m is inside)",
        lo=0.0,
        hi=89.0,
    )
    attention_min_half_width_m: float = setting(
        0.3, "the attention cone is never narrower than this either side of the axis", lo=0.0
    )
    switch_margin_m: float = setting(
        0.5, "another person must be this much closer to take attention", lo=0.0
    )
    passing_speed_mps: float = setting(
        0.5, "someone crossing sideways faster than this cannot take attention", lo=0.0
    )
    passer_ratio: float = setting(
        2.0,
        "sideways speed above this many times the speed toward the camera (and above "
        "passing_speed_mps) is a passer-by: never approaching, never taking attention",
        lo=0.0,
    )
    # approach and personal space
    speed_window_s: float = setting(0.25, "speed = slope of distance over this window", lo=0.02)
    approach_fall_m: float = setting(
        0.25,
        "approaching = distance fallen by this over approach_window_s, still coming closer "
        "(more than one step, so a step and standing sway are not an approach)",
        lo=0.0,
    )
    approach_window_s: float = setting(
        1.5, "the window of approach_fall_m (a 0.2 m/s walker falls 0.3 m in it)", lo=0.1
    )
    approach_speed_mps: float = setting(
        0.3, "paper_mode: coming closer faster than this is approaching"
    )
    approach_frames: int = setting(3, "paper_mode: for this many frames in a row", lo=1)
    release_speed_mps: float = setting(
        0.12, "approaching ends below this speed (and needs at least it)"
    )
    personal_space_m: float = setting(2.6, "closer than this is in the robot's personal space")
    personal_space_hysteresis_m: float = setting(0.15, "leaves it only beyond this much more")
    # the preview for viewers
    preview_hz: float = setting(2.0, "annotated preview images per second (0: none)", lo=0.0)
    preview_width: int = setting(320, "preview image width in pixels", lo=32, hi=1920)
    preview_quality: int = setting(70, "preview JPEG quality", lo=10, hi=100)
    # the service
    threads: int = setting(1, "OpenCV threads (the robot's PC is shared)", lo=1, hi=64)
    expect_width: int = setting(0, "drop frames of another width (0: any)", lo=0)
    expect_height: int = setting(0, "drop frames of another height (0: any)", lo=0)
    max_clock_skew_s: float = setting(
        30.0,
        "drop frames stamped further than this from this machine's clock (0: off; a recording "
        "played with source=bag is never checked)",
        lo=0.0,
    )
    reanchor_frames: int = setting(
        5, "this many frames in a row older than the newest, in order, start a new time line", lo=1
    )


OPTIONS = (
    Option("source", "source", "default: bus", choices=("bus", "realsense", "bag")),
    Option("file", "bag_file", "the recording, for 'bag'", metavar="file"),
    Option(
        "--no-real-time",
        "real_time",
        "play a recording as fast as it is processed (every frame, none skipped)",
        const="false",
    ),
    Option("--loop", "loop", "play a recording again at its end", const="true"),
    Option("--serial", "serial", "serial number of the RealSense to open"),
    Option("--preview-hz", "preview_hz", "preview images per second"),
    Option("--personal-space", "personal_space_m", "metres"),
    Option("--camera-height", "camera_height_m", "h_c, metres"),
    Option("--approach-speed", "approach_speed_mps", "m/s (paper mode)"),
    Option("--approach-fall", "approach_fall_m", "metres fallen over approach_window_s"),
    Option("--paper-mode", "paper_mode", "v3.0's attention and approach rules", const="true"),
    Option("--max-depth", "max_depth_m", "metres"),
)
