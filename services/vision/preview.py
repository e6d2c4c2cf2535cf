"""A small annotated picture of what vision sees, for a viewer: depth in false colour, every
track boxed (the attended user in white), its distance, height and speed, and APPROACH."""

from __future__ import annotations

import math

import cv2
import numpy as np

from common.messages import DepthFrame, PreviewImage
from services.vision.core import FrameResult

FONT = cv2.FONT_HERSHEY_SIMPLEX
WHITE, GREY, RED = (255, 255, 255), (150, 150, 150), (40, 40, 255)


def draw(frame: DepthFrame, result: FrameResult, width: int, max_depth_m: float) -> np.ndarray:
    """The annotated BGR picture, ``width`` pixels wide."""
    w = frame.depth_mm.shape[1]
    step = max(1, math.ceil(w / width))
    depth = frame.depth_mm[::step, ::step]
    scale = 255.0 / (max_depth_m * 1000.0)
    grey = np.clip(depth * scale, 0, 255).astype(np.uint8)
    img = cv2.applyColorMap(255 - grey, cv2.COLORMAP_TURBO)
    img[depth == 0] = 0
    attended = result.observation.track_id if result.observation.present else None
    for tr in result.tracks:
        x, y, bw, bh = (v // step for v in tr.bbox)
        colour = WHITE if tr.id == attended else GREY
        cv2.rectangle(img, (x, y), (x + bw, y + bh), colour, 2 if tr.id == attended else 1)
        text = f"#{tr.id} {tr.distance_m:.2f}m"
        if tr.height_m is not None:
            text += f" H{tr.height_m:.2f}"
        cv2.putText(img, text, (x, max(10, y - 4)), FONT, 0.35, colour, 1, cv2.LINE_AA)
        if tr.approaching:
            cv2.putText(img, "APPROACH", (x, y + 12), FONT, 0.4, RED, 1, cv2.LINE_AA)
    cv2.putText(img, f"t={frame.t:.2f}", (4, img.shape[0] - 6), FONT, 0.35, WHITE, 1, cv2.LINE_AA)
    return img


def encode(img: np.ndarray, seq: int, t: float, quality: int) -> PreviewImage:
    ok, jpeg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return PreviewImage(
        seq=seq,
        t=t,
        width=int(img.shape[1]),
        height=int(img.shape[0]),
        encoding="jpeg",
        data=np.asarray(jpeg, np.uint8).reshape(-1),
    )
