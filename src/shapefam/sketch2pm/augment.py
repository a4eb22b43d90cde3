"""Sketch augmentation on batches of ink maps ``(B, 1, S, S)`` in [0, 1] (1 = ink).

Random small affine warps, stroke-width jitter (dilation or erosion by a 3x3 max-pool) and small
gaps (short stretches of stroke erased), the ways a person's drawing differs from a synthetic
line drawing. All randomness comes from the given ``torch.Generator``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class AugmentConfig:
    rotate_deg: float = 6.0        # max |rotation|
    scale: float = 0.08            # scale in [1 - s, 1 + s]
    translate: float = 0.05        # max |shift| as a fraction of the image side
    p_thicken: float = 0.25        # chance of one 3x3 dilation
    p_thin: float = 0.15           # chance of one 3x3 erosion (skipped where strokes would vanish)
    gaps: int = 3                  # max number of erased squares per sketch
    gap_size: float = 0.04         # side of an erased square, fraction of the image side
    p_mirror: float = 0.0          # chance of a left-right mirror (rule sets with mirror_sided only)


def random_affine(x: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator) -> torch.Tensor:
    b = x.shape[0]
    u = lambda: torch.rand(b, generator=gen) * 2 - 1  # noqa: E731
    angle = u() * math.radians(cfg.rotate_deg)
    scale = 1 + u() * cfg.scale
    tx, ty = u() * cfg.translate * 2, u() * cfg.translate * 2  # grid units span 2
    cos, sin = torch.cos(angle) / scale, torch.sin(angle) / scale
    theta = torch.stack([torch.stack([cos, -sin, tx], 1), torch.stack([sin, cos, ty], 1)], 1)
    return resample_affine(x, theta)


def resample_affine(x: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """A batch (B, 1, S, S) resampled bilinearly through affine maps theta (B, 2, 3) in grid
    units (ink pushed out of the frame is lost, new area is paper); training's augmentation and
    the second look (:mod:`shapefam.sketch2pm.views`) both warp this way."""
    grid = F.affine_grid(theta.to(x.dtype), list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def stroke_jitter(x: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator) -> torch.Tensor:
    r = torch.rand(x.shape[0], generator=gen)
    thick = F.max_pool2d(x, 3, 1, 1)
    thin = -F.max_pool2d(-x, 3, 1, 1)
    # erosion erases 1-2 px strokes entirely; only thin sketches that keep most of their ink
    keeps = thin.flatten(1).sum(1) > 0.5 * x.flatten(1).sum(1)
    out = x.clone()
    sel_thick = r < cfg.p_thicken
    sel_thin = (r >= cfg.p_thicken) & (r < cfg.p_thicken + cfg.p_thin) & keeps
    out[sel_thick] = thick[sel_thick]
    out[sel_thin] = thin[sel_thin]
    return out


def random_gaps(x: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator) -> torch.Tensor:
    b, _, h, w = x.shape
    side = max(1, int(round(cfg.gap_size * min(h, w))))
    out = x.clone()
    counts = torch.randint(0, cfg.gaps + 1, (b,), generator=gen)
    for i in range(b):
        ink = torch.nonzero(x[i, 0] > 0.5)
        if len(ink) == 0:
            continue
        for _ in range(int(counts[i])):  # centre a gap on an ink pixel so it cuts a stroke
            cy, cx = ink[int(torch.randint(len(ink), (1,), generator=gen))].tolist()
            y0, x0 = max(cy - side // 2, 0), max(cx - side // 2, 0)
            out[i, 0, y0:y0 + side, x0:x0 + side] = 0
    return out


def mirror_batch(x: torch.Tensor, continuous: torch.Tensor, sided: list[int], p: float,
                 gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Mirror each sketch left to right with probability ``p``; the normalized continuous targets
    at ``sided`` (parameters with ranges symmetric about 0 that change sign) become 1 - t."""
    sel = torch.rand(x.shape[0], generator=gen) < p
    if not bool(sel.any()):
        return x, continuous
    x, continuous = x.clone(), continuous.clone()
    x[sel] = torch.flip(x[sel], dims=[-1])
    if sided:
        cols = torch.tensor(sided)
        rows = torch.nonzero(sel).squeeze(1)
        continuous[rows[:, None], cols] = 1.0 - continuous[rows[:, None], cols]
    return x, continuous


def augment_batch(x: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator) -> torch.Tensor:
    """Apply gaps, stroke jitter and an affine warp to a batch (B, 1, S, S) of ink maps."""
    x = random_gaps(x, cfg, gen)
    x = stroke_jitter(x, cfg, gen)
    return random_affine(x, cfg, gen).clamp_(0, 1)
