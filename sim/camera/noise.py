"""What a RealSense stereo depth camera does to a perfect depth image.

- Depth noise grows with the square of depth, as in any stereo camera:
  ``σ_z = z² · σ_d / (f · B)`` for a sub-pixel disparity noise ``σ_d`` and baseline ``B``
  (D435: B = 50 mm, σ_d ≈ 0.08 px: 2.5 mm at 1 m, 10 mm at 2 m, 22 mm at 3 m). Part of it is
  spatially correlated (blotches of ``cell_px``), so averaging pixels does not remove it all.
- Depth is quantised in disparity (1/32 px steps) and then to whole millimetres.
- Depth edges lose pixels (holes), a few get a depth between the two sides (flying pixels),
  and some on the far side take the near side's depth: stereo matching fattens foreground
  silhouettes by about a pixel, so a head can look a row taller than it is.
- Random pixels and a few random patches read 0 (no depth), as do ranges outside 0.28–10 m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Depth = npt.NDArray[np.float32]
DepthMM = npt.NDArray[np.uint16]
FAR = 100.0  # stands in for "nothing there" while computing


@dataclass(frozen=True)
class NoiseModel:
    baseline_m: float = 0.050
    subpixel_px: float = 0.08
    correlated_share: float = 0.5  # share of the noise variance that comes in blotches
    cell_px: int = 16
    disparity_step_px: float = 1 / 32
    edge_jump_m: float = 0.06
    edge_holes: float = 0.5  # probability an edge pixel reads 0
    flying_pixels: float = 0.08  # probability an edge pixel reads between the two sides
    fattening: float = 0.3  # probability a far-side edge pixel reads the near side's depth
    dropout: float = 0.01
    patches_per_frame: float = 1.0
    patch_radius_px: tuple[int, int] = (4, 18)
    min_range_m: float = 0.28
    max_range_m: float = 10.0


def to_millimetres(depth: Depth, min_m: float = 0.28, max_m: float = 10.0) -> DepthMM:
    """Metres (``inf`` or 0 = nothing) → uint16 millimetres with 0 outside the range."""
    ok = np.isfinite(depth) & (depth >= min_m) & (depth <= max_m)
    mm = np.where(ok, np.rint(depth * 1000.0), 0.0)
    return mm.astype(np.uint16)


def add_noise(depth: Depth, fx: float, model: NoiseModel, rng: np.random.Generator) -> DepthMM:
    """A noisy RealSense-like reading of the perfect ``depth`` (metres, ``inf`` = nothing)."""
    h, w = depth.shape
    finite = np.isfinite(depth)
    capped = np.where(finite, depth, np.float32(FAR)).astype(np.float32)

    sigma = capped * capped * np.float32(model.subpixel_px / (fx * model.baseline_m))
    white = _slice_of(_NORMAL, h * w, rng).reshape(h, w)
    cells = rng.standard_normal(
        (math.ceil(h / model.cell_px), math.ceil(w / model.cell_px)), dtype=np.float32
    )
    blotches = np.repeat(np.repeat(cells, model.cell_px, 0), model.cell_px, 1)[:h, :w]
    share = model.correlated_share
    z = capped + sigma * (math.sqrt(1 - share) * white + math.sqrt(share) * blotches)
    fb = np.float32(fx * model.baseline_m)
    step = np.float32(model.disparity_step_px)
    z = fb / (np.maximum(np.rint(fb / np.maximum(z, 0.05) / step), 1) * step)
    z[~finite] = 0

    flat, out = capped.ravel(), z.ravel()
    edges = np.flatnonzero(_edges(capped, model.edge_jump_m))
    u = rng.random(len(edges), dtype=np.float32)
    near = _nearest_neighbour(flat, edges, w)
    fat = (near < flat[edges] - model.edge_jump_m) & (u > 1 - model.fattening)
    right = flat[np.minimum(edges + 1, len(flat) - 1)]
    flying = (u < model.flying_pixels) & (right < FAR) & (flat[edges] < FAR)
    hole = (u >= model.flying_pixels) & (u < model.flying_pixels + model.edge_holes)
    noise = out[edges] - flat[edges]
    out[edges[fat]] = near[fat] + np.where(finite.ravel()[edges[fat]], noise[fat], 0)
    out[edges[flying]] = 0.5 * (out[edges[flying]] + right[flying])
    out[edges[hole & ~fat]] = 0
    out[rng.integers(0, len(out), rng.binomial(len(out), model.dropout))] = 0
    for _ in range(rng.poisson(model.patches_per_frame)):
        _patch(z, rng, model.patch_radius_px)
    return to_millimetres(z, model.min_range_m, model.max_range_m)


def _nearest_neighbour(flat: Depth, at: npt.NDArray[np.intp], width: int) -> Depth:
    """The smallest depth among the four neighbours of the flat indices ``at``."""
    n = len(flat)
    col = at % width
    best = np.full(len(at), np.float32(FAR))
    for shift, ok in (
        (-width, at >= width),
        (width, at < n - width),
        (-1, col > 0),
        (1, col < width - 1),
    ):
        best = np.where(ok, np.minimum(best, flat[np.clip(at + shift, 0, n - 1)]), best)
    return best


def _slice_of(bank: _Bank, n: int, rng: np.random.Generator) -> Depth:
    """``n`` random numbers: a randomly placed window of a bank drawn once (drawing ~1M
    Gaussians costs ~10 ms a frame; a window of a bank three frames long costs nothing)."""
    values = bank.values(n)
    start = int(rng.integers(0, len(values) - n + 1))
    return values[start : start + n]


class _Bank:
    def __init__(self, draw: Callable[[np.random.Generator, int], Depth]) -> None:
        self._draw = draw
        self._values: Depth = np.zeros(0, np.float32)

    def values(self, n: int) -> Depth:
        if len(self._values) < 3 * n:
            self._values = self._draw(np.random.default_rng(20240601), 3 * n)
        return self._values


_NORMAL = _Bank(lambda rng, n: rng.standard_normal(n, dtype=np.float32))


def _edges(depth: Depth, jump_m: float) -> npt.NDArray[np.bool_]:
    """Pixels next to a depth step larger than ``jump_m`` (both sides of the step)."""
    edge = np.zeros(depth.shape, bool)
    horizontal = np.abs(np.diff(depth, axis=1)) > jump_m
    vertical = np.abs(np.diff(depth, axis=0)) > jump_m
    edge[:, 1:] |= horizontal
    edge[:, :-1] |= horizontal
    edge[1:, :] |= vertical
    edge[:-1, :] |= vertical
    return edge


def _patch(z: Depth, rng: np.random.Generator, radius_px: tuple[int, int]) -> None:
    h, w = z.shape
    r = int(rng.integers(radius_px[0], radius_px[1] + 1))
    cy, cx = int(rng.integers(0, h)), int(rng.integers(0, w))
    y0, y1, x0, x1 = max(0, cy - r), min(h, cy + r + 1), max(0, cx - r), min(w, cx + r + 1)
    yy, xx = np.ogrid[y0:y1, x0:x1]
    disc = (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    z[y0:y1, x0:x1][disc] = 0
