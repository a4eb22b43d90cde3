"""A second look at uncertain sketches: the classifier also reads slightly turned or zoomed copies.

Where the network's best discrete reading is unsure (its joint probability under a threshold),
the classification branch reads the drawing again turned by a few degrees (and, if set, zoomed
a little in or out), all warped copies in one batch, and the per-parameter probabilities of all
readings are averaged. The warps are ones training's augmentation draws (±6°, ±8 % scale), so
the network has seen drawings like them; a confident sketch costs nothing extra. Whether and how
a model takes a second look is a setting of the model (:class:`SecondLook`, stored in its
checkpoint, ``meta["second_look"]``), chosen on drawings that are neither training nor test
data (``benchmarks/sketch2pm_diagnostics.py second-look``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shapefam.errors import InputError
from shapefam.sketch2pm.augment import resample_affine

__all__ = ["SecondLook", "warp_batch", "second_look_probabilities"]


@dataclass(frozen=True)
class SecondLook:
    """When and how the classifier reads a sketch again.

    Attributes
    ----------
    angles : tuple of float
        Rotations (degrees) of extra readings.
    zooms : tuple of float
        Magnifications of extra readings (1.06: the drawing 6 % larger about the centre).
    below : float
        Take the second look where the best joint probability is under this (1.0: always).
    """

    angles: tuple[float, ...] = (4.0, -4.0)
    zooms: tuple[float, ...] = ()
    below: float = 0.95

    def __post_init__(self):
        if not all(math.isfinite(a) and abs(a) <= 30 for a in self.angles):
            raise InputError(f"angles must be degrees in [-30, 30], got {self.angles!r}",
                             field="second_look.angles")
        if not all(math.isfinite(z) and 0.5 <= z <= 2.0 for z in self.zooms):
            raise InputError(f"zooms must be in [0.5, 2], got {self.zooms!r}",
                             field="second_look.zooms")
        if not self.angles and not self.zooms:
            raise InputError("a second look needs at least one angle or zoom",
                             field="second_look.angles")
        if not 0.0 < self.below <= 1.0:
            raise InputError(f"below must be in (0, 1], got {self.below!r}", field="second_look.below")

    def unsure(self, best):
        """Which sketches get the second look, from their best reading's probability (a
        tensor or array); ``below`` 1.0 means all of them (a probability may round to 1)."""
        return best < self.below if self.below < 1.0 else best == best

    @property
    def warps(self) -> list[tuple[float, float]]:
        """(degrees, zoom) of each extra reading."""
        return [(a, 1.0) for a in self.angles] + [(0.0, z) for z in self.zooms]

    def to_dict(self) -> dict:
        return {"angles": list(self.angles), "zooms": list(self.zooms), "below": self.below}

    @classmethod
    def from_dict(cls, d: dict | None) -> "SecondLook | None":
        if not d:
            return None
        try:
            return cls(tuple(float(a) for a in d.get("angles", ())),
                       tuple(float(z) for z in d.get("zooms", ())), float(d["below"]))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise InputError(f"a second-look setting needs angles and/or zooms (lists) and "
                             f"below (a probability), got {d!r}", field="second_look") from e


def warp_batch(x: torch.Tensor, degrees: float = 0.0, zoom: float = 1.0) -> torch.Tensor:
    """Turn and magnify a batch (B, 1, S, S) of ink maps about the image centre, resampled
    the way training's augmentation resamples (:func:`~shapefam.sketch2pm.augment.resample_affine`)."""
    a = math.radians(degrees)
    c, s = math.cos(a) / zoom, math.sin(a) / zoom
    theta = torch.tensor([[c, -s, 0.0], [s, c, 0.0]], dtype=x.dtype).expand(x.shape[0], 2, 3)
    return resample_affine(x, theta).clamp_(0, 1)


def second_look_probabilities(classify, x: torch.Tensor, probs: list[torch.Tensor],
                              look: SecondLook, rows: torch.Tensor) -> list[torch.Tensor]:
    """``probs`` (one (B, n_r) tensor per discrete parameter, from ``x`` as drawn) with the rows
    ``rows`` replaced by the mean over that reading and ``classify`` of each warped copy
    (``classify(x)`` returns the same list of probabilities)."""
    if rows.numel() == 0:
        return probs
    sub = x[rows]
    warps = look.warps
    # every warped copy in one batch: one forward pass instead of one per warp
    warped = classify(torch.cat([warp_batch(sub, d, z) for d, z in warps]))
    n = len(rows)
    out = [p.clone() for p in probs]
    for j, p in enumerate(probs):
        readings = torch.stack([p[rows]] + [warped[j][k * n:(k + 1) * n] for k in range(len(warps))])
        out[j][rows] = readings.mean(0)
    return out
