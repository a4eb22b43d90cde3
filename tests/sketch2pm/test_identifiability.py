"""shapefam.sketch2pm.identifiability: the regression-error floor measured by slices."""
import numpy as np
import pytest
from shapefam.errors import InputError
from shapefam.procedural import get_ruleset
from shapefam.sketch2pm.identifiability import (alike_interval, differing_ink, regression_floor,
                                                shape_scale_slice, shape_slices)


class OneParameterDrawer:
    """Draws a bar whose length shows only ``width`` (in 8 steps) and nothing else, so every
    other jewelry parameter is invisible to it."""

    def __init__(self):
        self.ruleset = get_ruleset("jewelry")
        self.calls = 0

    def draw(self, params, views=None, seed=0):
        self.calls += 1
        c = self.ruleset.space.parameter("width")
        step = int(round(7 * (params["width"] - c.low) / (c.high - c.low)))
        img = np.full((32, 32), 255, np.uint8)
        img[16, 2:4 + 3 * step] = 0
        return [img]


def test_the_interval_of_alike_values_is_found_to_a_fraction_of_a_grid_step():
    asked = []

    def alike(u):
        asked.append(u)
        return 0.23 <= u <= 0.61
    lo, hi = alike_interval(0.4, alike, grid=11, refine=4)
    assert abs(lo - 0.23) <= 0.1 / 16 and abs(hi - 0.61) <= 0.1 / 16
    # the grid walk stops at the first mismatch each way: 0.3, 0.2 down; 0.5, 0.6, 0.7 up
    assert asked[:2] == [pytest.approx(0.3), pytest.approx(0.2)] and len(asked) == 2 + 4 + 3 + 4
    # nothing alike: the value alone; everything alike: the whole range
    alone = alike_interval(0.4, lambda u: False, grid=11, refine=3)
    assert alone == pytest.approx((0.4, 0.4), abs=0.1 / 8)
    assert alike_interval(0.4, lambda u: True, grid=11) == (0.0, 1.0)
    assert alike_interval(0.0, lambda u: True, grid=5) == (0.0, 1.0)


def test_differing_ink_ignores_a_one_pixel_shift_and_counts_a_new_stroke():
    a = np.full((32, 32), 255, np.uint8)
    a[10, 4:28] = 0
    b = np.roll(a, 1, axis=0)
    assert differing_ink(a, a) == 0 and differing_ink(a, b) == 0
    c = a.copy()
    c[20:23, 10:13] = 0
    assert differing_ink(a, c) == 9
    assert differing_ink(a, None) == 24


def test_an_invisible_parameter_has_the_floor_of_a_uniform_guess_and_a_visible_one_none():
    drawer = OneParameterDrawer()
    rs = drawer.ruleset
    rng = np.random.default_rng(3)
    params = [rs.sample(rng) for _ in range(40)]
    rows = [shape_slices(drawer, p, grid=8, tolerances=(0,)) for p in params]
    width = [r["width"][0] for r in rows]
    thickness = [r["thickness"][0] for r in rows]
    # width shows in 8 steps: S is the value's own step, 1/7 wide, so its midpoint is near
    assert max(width) <= 1 / 14 + 1 / 7 / 8
    # thickness never shows: S is the whole range, so the error is |x - 1/2| of a uniform x
    xs = [(p["thickness"] - 0.06) / 0.1 for p in params]
    assert thickness == pytest.approx([abs(x - 0.5) for x in xs])
    assert np.mean(thickness) == pytest.approx(0.25, abs=0.05)


def test_slices_cover_exactly_the_applicable_parameters():
    drawer = OneParameterDrawer()
    rs = drawer.ruleset
    p = rs.sample(np.random.default_rng(0))
    row = shape_slices(drawer, p, grid=3, tolerances=(0, 5))
    applicable = {c.name for c, m in zip(rs.space.continuous, rs.space.mask(p)) if m}
    assert set(row) == applicable
    assert all(set(v) == {0, 5} for v in row.values())


def test_regression_floor_on_real_drawings_pools_the_parameters_it_applies_to():
    res = regression_floor("trees", shapes=1, size=64, grid=2, tolerances=(0, 50), refine=1, workers=1)
    assert res.shapes == 1 and set(res.floor) == {0, 50}
    names = set(res.floor[0])
    assert names and all(res.applies[n] == 1 for n in names)
    for t in (0, 50):
        assert all(0.0 <= v <= 0.5 for v in res.floor[t].values())
        assert res.pooled[t] == pytest.approx(np.mean(list(res.floor[t].values())))
    d = res.to_dict()
    assert d["pooled"]["0"] == res.pooled[0] and d["grid"] == 2
    assert len(res.per_shape) == 1 and set(res.per_shape[0]) == names


@pytest.mark.parametrize("kw, field", [({"shapes": 0}, "shapes"), ({"grid": 1}, "grid"),
                                       ({"size": 8}, "size")])
def test_regression_floor_refuses_settings_that_measure_nothing(kw, field):
    with pytest.raises(InputError) as e:
        regression_floor("trees", **kw)
    assert e.value.field == field


def test_an_integer_parameter_walks_its_integers_only():
    asked = []

    def alike(u):
        asked.append(u)
        return u <= 0.5
    values = np.arange(5) / 4           # a count from 0 to 4
    assert alike_interval(0.25, alike, grid=11, values=values) == (0.0, 0.5)
    assert sorted(asked) == [0.0, 0.5, 0.75]      # no value between the integers is drawn
    assert alike_interval(0.25, lambda u: False, grid=11, values=values) == (0.25, 0.25)


def test_a_count_the_drawing_shows_has_no_floor():
    """deco_count is sampled as an integer and a drawing shows every bead: S is the count itself
    (sliced over a continuous grid, its rounding bin would have counted as a floor)."""
    drawer = OneParameterDrawer()
    rs = drawer.ruleset
    base = drawer.draw

    def draw(params, views=None, seed=0):
        img = base(params, views, seed)[0].copy()
        img[20, 2:2 + int(round(params["deco_count"]))] = 0
        return [img]
    drawer.draw = draw
    rows = [shape_slices(drawer, rs.sample(np.random.default_rng(k)), grid=5) for k in range(5)]
    assert all(r["deco_count"][0] == 0.0 for r in rows)


class RatioDrawer:
    """Draws containers by the ratio height / belly_radius only (so every scale draws alike),
    or, with ``absolute=True``, by the height itself (so the drawing shows the scale)."""

    def __init__(self, absolute: bool = False):
        self.ruleset = get_ruleset("containers")
        self.absolute = absolute

    def draw(self, params, views=None, seed=0):
        x = params["height"] if self.absolute else params["height"] / params["belly_radius"]
        img = np.full((32, 32), 255, np.uint8)
        img[16, : 2 + int(x * 40) % 30] = 0
        return [img]


def _lengths_of(rs, p):
    mask = rs.space.mask(p)
    return [c for c, m in zip(rs.space.continuous, mask) if m and c.name in rs.lengths]


def test_a_drawing_blind_to_scale_hides_every_scale_the_ranges_allow():
    drawer = RatioDrawer()
    rs = drawer.ruleset
    for k in range(4):
        p = rs.sample(np.random.default_rng(k))
        row = shape_scale_slice(drawer, p, grid=6, tolerances=(0,))
        lengths = _lengths_of(rs, p)
        lo = max(c.low / p[c.name] for c in lengths if p[c.name] > 0)
        hi = min(c.high / p[c.name] for c in lengths if p[c.name] > 0)
        assert row["_interval"][0] == pytest.approx((lo, hi))
        k_ = len(lengths)
        s_m = ((lo ** k_ + hi ** k_) / 2) ** (1 / k_)
        for c in lengths:
            assert row[c.name][0] == pytest.approx(abs(p[c.name] - s_m * p[c.name]) / (c.high - c.low))
        others = {c.name for c, m in zip(rs.space.continuous, rs.space.mask(p)) if m} - set(rs.lengths)
        assert others and all(row[n][0] == 0.0 for n in others)


def test_a_drawing_that_shows_the_scale_pins_it():
    drawer = RatioDrawer(absolute=True)
    rs = drawer.ruleset
    p = rs.sample(np.random.default_rng(1))
    row = shape_scale_slice(drawer, p, grid=11, tolerances=(0,), refine=6)
    s_lo, s_hi = row["_interval"][0]
    assert s_lo <= 1.0 <= s_hi and s_hi / s_lo < 1.1
    assert all(v[0] < 0.02 for n, v in row.items() if n != "_interval")


def test_the_scale_guess_is_the_median_of_its_posterior():
    from shapefam.sketch2pm.identifiability import _posterior_median_scale

    assert _posterior_median_scale(0.8, 1.2, 1) == pytest.approx(1.0)
    s = np.linspace(0.7, 1.3, 200001)
    w = s ** 2                                   # k = 3 lengths: density s^(k-1)
    cdf = np.cumsum(w) / w.sum()
    assert _posterior_median_scale(0.7, 1.3, 3) == pytest.approx(s[np.searchsorted(cdf, 0.5)], abs=1e-4)


def test_the_trees_lengths_scale_the_whole_tree():
    """Multiplying RuleSet.lengths by s builds the tree scaled by s (up to the trunk's fixed
    0.02 below the ground line), so a sketch fitted to its square hides s."""
    rs = get_ruleset("trees")
    rng = np.random.default_rng(5)
    p = rs.sample(rng)
    s = 1.04
    q = dict(p, **{n: p[n] * s for n in rs.lengths})
    a, b = rs.build(p, seed=3), rs.build(q, seed=3)
    va, vb = np.asarray(a.vertices), np.asarray(b.vertices)
    assert va.shape == vb.shape
    assert np.abs(vb - s * va).max() < 0.002 * np.abs(va).max()


def test_every_declared_length_is_a_continuous_parameter():
    from shapefam.procedural import available_rulesets

    for name in available_rulesets():
        rs = get_ruleset(name)
        names = {c.name: c for c in rs.space.continuous}
        assert all(n in names and not names[n].integer for n in rs.lengths), name
    assert get_ruleset("jewelry").lengths == ()         # the body is 1 high: no scale to hide


def test_the_scale_floor_needs_a_rule_set_with_lengths():
    with pytest.raises(InputError) as e:
        regression_floor("jewelry", slices="scale")
    assert e.value.field == "slices"
    with pytest.raises(InputError) as e:
        regression_floor("trees", slices="diagonal")
    assert e.value.field == "slices"


def test_the_scale_floor_on_real_tree_drawings():
    res = regression_floor("trees", shapes=2, size=64, grid=3, tolerances=(0,), refine=1, slices="scale")
    assert res.slices == "scale" and res.to_dict()["slices"] == "scale"
    assert set(res.floor[0]) >= {"height", "trunk_width"}
    assert all(0.0 <= v <= 0.5 for v in res.floor[0].values())
    assert res.floor[0]["branch_angle"] == 0.0          # only the lengths move
