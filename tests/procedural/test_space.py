"""ParameterSpace: ranges, normalization round trip, masks (Eq. 2.4), validation, JSON."""
import numpy as np
import pytest

from shapefam.errors import InputError
from shapefam.procedural.space import ContinuousParameter, DiscreteParameter, ParameterSpace


def make_space():
    return ParameterSpace(
        [ContinuousParameter("height", 0.5, 2.0, "m"),
         ContinuousParameter("angle", -90, 90, "deg", default=10.0),
         ContinuousParameter("neck", 0.0, 0.3),
         ContinuousParameter("gem", 0.1, 0.2)],
        [DiscreteParameter("type", ("vase", "bowl", "cup")),
         DiscreteParameter("finish", ("gold", "silver"))],
        applies={"vase": {"neck"}, ("cup", "gold"): {"gem"}, "finish=silver": {"neck"}})


def test_defaults_and_counts():
    s = make_space()
    d = s.default()
    assert d == {"height": 1.25, "angle": 10.0, "neck": 0.15, "gem": pytest.approx(0.15), "type": "vase", "finish": "gold"}
    assert s.num_discrete_combinations == 6
    assert s.num_discrete_values == 5
    combos = s.combinations()
    assert len(combos) == 6 and combos[0] == {"type": "vase", "finish": "gold"}
    assert [s.combination_index(c) for c in combos] == list(range(6))
    assert s.discrete_indices({"type": "cup", "finish": "silver"}).tolist() == [2, 1]


def test_normalize_hand_values_and_round_trip():
    s = make_space()
    p = {"height": 0.5, "angle": 45.0, "neck": 0.3, "gem": 0.125, "type": "bowl", "finish": "gold"}
    v = s.normalize(p)
    np.testing.assert_allclose(v, [0.0, 0.75, 1.0, 0.25])
    back = s.denormalize(v, p)
    assert back == p
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = s.sample(rng)
        r = s.denormalize(s.normalize(q), q)
        assert set(r) == set(q) and r["type"] == q["type"]
        np.testing.assert_allclose([r[n] for n in s.continuous_names], [q[n] for n in s.continuous_names],
                                   rtol=0, atol=1e-12)
    with pytest.raises(InputError, match="angle"):
        s.denormalize([0.5, 1.5, 0.0, 0.0])
    with pytest.raises(InputError, match="shape"):
        s.denormalize([0.5])


def test_masks_follow_applies():
    s = make_space()
    #            height angle neck  gem
    assert s.mask({"type": "vase", "finish": "gold"}).tolist() == [True, True, True, False]
    assert s.mask({"type": "bowl", "finish": "gold"}).tolist() == [True, True, False, False]
    assert s.mask({"type": "cup", "finish": "gold"}).tolist() == [True, True, False, True]
    assert s.mask({"type": "cup", "finish": "silver"}).tolist() == [True, True, True, False]
    assert s.applicable({"type": "bowl", "finish": "silver"}) == ("height", "angle", "neck")
    m = s.mask({"type": "bowl", "finish": "gold"})
    m[:] = False  # a copy: the cache is not touched
    assert s.mask({"type": "bowl", "finish": "gold"})[0]
    with pytest.raises(InputError, match="type"):
        s.mask({"finish": "gold"})


def test_validate_errors_name_parameter_value_and_range():
    s = make_space()
    ok = s.default()
    assert s.validate(ok) == ok
    with pytest.raises(InputError, match=r"height.*3.*\[0.5, 2\] m"):
        s.validate({**ok, "height": 3.0})
    with pytest.raises(InputError, match="angle.*missing"):
        s.validate({k: v for k, v in ok.items() if k != "angle"})
    with pytest.raises(InputError, match="unknown parameter"):
        s.validate({**ok, "colour": 1.0})
    with pytest.raises(InputError, match="type.*'jar'.*vase, bowl, cup"):
        s.validate({**ok, "type": "jar"})
    with pytest.raises(InputError, match="neck"):
        s.validate({**ok, "neck": float("nan")})
    with pytest.raises(InputError, match="number"):
        s.validate({**ok, "neck": "0.1"})
    assert s.with_defaults({"type": "cup"})["type"] == "cup"


def test_bad_definitions_raise():
    with pytest.raises(InputError, match="low < high"):
        ContinuousParameter("x", 1.0, 1.0)
    with pytest.raises(InputError, match="default"):
        ContinuousParameter("x", 0.0, 1.0, default=2.0)
    with pytest.raises(InputError, match="repeat"):
        DiscreteParameter("t", ("a", "a"))
    c = [ContinuousParameter("x", 0, 1)]
    with pytest.raises(InputError, match="unknown continuous"):
        ParameterSpace(c, [DiscreteParameter("t", ("a", "b"))], {"a": {"y"}})
    with pytest.raises(InputError, match="no discrete parameter has the value"):
        ParameterSpace(c, [DiscreteParameter("t", ("a", "b"))], {"z": {"x"}})
    with pytest.raises(InputError, match="repeat"):
        ParameterSpace([ContinuousParameter("t", 0, 1)], [DiscreteParameter("t", ("a",))])


def test_sample_is_seeded_in_range_and_fixable():
    s = make_space()
    a, b = s.sample(7), s.sample(7)
    assert a == b
    s.validate(a)
    fixed = [s.sample(i, {"type": "cup"})["type"] for i in range(10)]
    assert fixed == ["cup"] * 10
    seen = {s.sample(i)["type"] for i in range(40)}
    assert seen == {"vase", "bowl", "cup"}


def test_json_round_trip():
    s = make_space()
    t = ParameterSpace.from_json(s.to_json())
    assert t == s
    for combo in s.combinations():
        assert t.mask(combo).tolist() == s.mask(combo).tolist()
    assert t.continuous[1].unit == "deg" and t.continuous[1].default == 10.0
    with pytest.raises(InputError, match="JSON"):
        ParameterSpace.from_json("{not json")
    with pytest.raises(InputError, match="parameter space"):
        ParameterSpace.from_json('{"discrete": []}')


def test_excluded_combinations_are_never_seen():
    from shapefam.procedural.space import ContinuousParameter, DiscreteParameter, ParameterSpace
    space = ParameterSpace([ContinuousParameter("w", 0.0, 1.0)],
                           [DiscreteParameter("a", ("x", "y")), DiscreteParameter("b", ("p", "q"))],
                           exclude=[("y", "q")])
    assert space.num_discrete_combinations == 3
    assert {"a": "y", "b": "q"} not in space.combinations()
    assert [space.combination_index(c) for c in space.combinations()] == [0, 1, 2]
    with pytest.raises(InputError, match="excluded"):
        space.validate({"w": 0.5, "a": "y", "b": "q"})
    with pytest.raises(InputError, match="excluded"):
        space.sample(0, {"a": "y", "b": "q"})
    draws = {(p["a"], p["b"]) for p in (space.sample(s) for s in range(60))}
    assert draws == {("x", "p"), ("x", "q"), ("y", "p")}
    assert all(space.sample(s, {"a": "y"})["b"] == "p" for s in range(10))
    back = ParameterSpace.from_json(space.to_json())
    assert back == space and back.num_discrete_combinations == 3
    with pytest.raises(InputError):
        ParameterSpace([ContinuousParameter("w", 0.0, 1.0)], [DiscreteParameter("a", ("x",))],
                       exclude=[("z",)])


def test_integer_parameters_are_sampled_as_equally_likely_integers():
    from shapefam.procedural.space import ContinuousParameter as C
    from shapefam.procedural.space import ParameterSpace

    space = ParameterSpace((C("legs", 3.0, 6.0, "count"), C("size", 0.0, 1.0)), ())
    assert space.parameter("legs").integer and not space.parameter("size").integer
    legs = np.array([space.sample(i)["legs"] for i in range(4000)])
    assert set(np.unique(legs)) == {3.0, 4.0, 5.0, 6.0}
    freq = np.bincount(legs.astype(int) - 3) / len(legs)
    assert np.all(np.abs(freq - 0.25) < 0.03)        # endpoints as likely as inner values
    # labels normalize the built value exactly: integers map onto k / 3
    assert np.allclose(space.normalize({"legs": 4.0, "size": 0.5})[0], 1 / 3)


def test_integer_parameter_builds_rounded_and_round_trips_json():
    from shapefam.procedural.space import ContinuousParameter as C
    from shapefam.procedural.space import ParameterSpace

    p = C("n", 0.0, 2.0, "count")
    assert [p.built_value(v) for v in (-0.3, 0.49, 0.51, 1.8, 9.0)] == [0.0, 0.0, 1.0, 2.0, 2.0]
    assert [p.from_uniform(u) for u in (0.0, 0.33, 0.34, 0.99, 1.0)] == [0.0, 0.0, 1.0, 2.0, 2.0]
    space = ParameterSpace((p, C("x", 0.0, 1.0, "count", integer=False)), ())
    again = ParameterSpace.from_dict(space.to_dict())
    assert again.parameter("n").integer and not again.parameter("x").integer
    with pytest.raises(InputError, match="integer bounds"):
        C("m", 0.5, 2.0, "count")
