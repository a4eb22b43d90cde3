"""Limits and knobs of the web app, one frozen dataclass (passed to :func:`create_app`)."""
from __future__ import annotations

from dataclasses import dataclass

from shapefam.errors import InputError


@dataclass(frozen=True)
class WebSettings:
    """Input limits, time-outs and cache sizes of the web app.

    Parameters
    ----------
    max_upload_bytes : int
        Largest accepted request body (an uploaded image or a JSON document); larger gets 413.
    max_image_side : int
        Largest width or height of an uploaded image (guards against decompression bombs).
    max_strokes, max_points : int
        Most strokes per sketch and most points over all strokes.
    max_canvas_side : int
        Largest canvas width or height a stroke sketch may claim.
    max_k : int
        Most suggestions one request may ask for.
    request_timeout_s : float
        Wall-clock limit of the CPU work behind one request; past it the answer is 504.
    mesh_cache_size : int
        Exported mesh files kept in memory (LRU, keyed by rule set, parameters, seed and format).
    known_params_size : int
        Parameter sets remembered behind suggestion mesh URLs (LRU); an evicted URL answers 404.
    workers : int
        Threads that run suggestions and mesh builds (requests beyond them queue).
    max_refine_steps : int
        Most refining steps a request may ask for (``refine``; each draws every suggestion).
    max_fit_evaluations : int
        Most drawings per suggestion a request may ask for when it fits the suggestions to the
        sketch (``fit``; each drawing of a 3D shape costs ~0.1 s, and k suggestions are fitted).
    """

    max_upload_bytes: int = 2 * 1024 * 1024
    max_image_side: int = 4096
    max_strokes: int = 1000
    max_points: int = 50_000
    max_canvas_side: int = 4096
    max_k: int = 10
    request_timeout_s: float = 30.0
    mesh_cache_size: int = 48
    known_params_size: int = 4096
    workers: int = 4
    max_fit_evaluations: int = 30
    max_refine_steps: int = 4

    def __post_init__(self):
        for name in ("max_upload_bytes", "max_image_side", "max_strokes", "max_points",
                     "max_canvas_side", "max_k", "mesh_cache_size", "known_params_size", "workers",
                     "max_fit_evaluations", "max_refine_steps"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"must be >= 1, got {getattr(self, name)!r}", field=name)
        if not self.request_timeout_s > 0:
            raise InputError(f"must be > 0, got {self.request_timeout_s!r}", field="request_timeout_s")
