"""The held-out generated shapes the segmentation, PSB and scan benchmarks share: the local views
of 256 samples of each, rendered once with a descriptor network's own view settings into
out/bench_cache/ (resumable), and the posed meshes the samples lie on."""
from __future__ import annotations

from pathlib import Path

CACHE = Path(__file__).resolve().parent.parent / "out" / "bench_cache"


def held_out_views(describer, family: str, first: int, count: int):
    """``(config, shape_views, posed_shapes)`` for seeds ``first .. first + count - 1``."""
    from shapefam.datasets.families import make_shape
    from shapefam.descriptors.views import ViewSetConfig, build_view_set, load_view_set

    v = describer.views
    config = ViewSetConfig(family, points=256, image_size=int(v["image_size"]),
                           num_directions=int(v["num_directions"]), k=int(v["k"]),
                           distances=tuple(v["distances"]), up=v.get("up", "world"))
    seeds = list(range(first, first + count))
    folder = CACHE / f"seg_{family}_{first}_{config.image_size}{config.up[0]}"
    build_view_set(folder, config, seeds)
    _, shapes = load_view_set(folder, seeds)
    posed = [make_shape(family, s.seed, rotate=config.rotate, name=s.name) for s in shapes]
    return config, shapes, posed
