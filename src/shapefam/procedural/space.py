"""Parameter spaces of procedural rule sets (thesis 2.3, Eq. 2.4).

A rule set has *continuous* parameters with physical ranges (a height in scene units, an angle
in degrees, a count that the rule set rounds) and *discrete* parameters with named values (the
shape type or style). Learning works on continuous values normalized to [0, 1] (the thesis's
sigmoid regression outputs, Eq. 2.2) and, because "not all continuous parameters are shared
across different types (classes) of shapes", on a binary mask per discrete choice: the indicator
``delta_c`` of Eq. 2.4, :meth:`ParameterSpace.mask`.

A parameter set (``Params``) is a plain ``dict`` ``{name: float | str}``: floats for continuous
parameters, value names for discrete ones.

Which continuous parameters apply
---------------------------------
``applies`` maps a key to a set of continuous parameter names. A key is either

* one discrete value, ``"vase"`` (or ``"body=vase"`` when value names repeat across discrete
  parameters), or
* a full combination, a tuple with one value per discrete parameter, ``("vase", "gold")``.

A continuous parameter named in *no* entry is shared: it applies always. A parameter named in some
entry applies exactly when one of the chosen values (or the chosen combination) lists it.
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from shapefam.errors import InputError

Params = dict  # {name: float | str}

__all__ = ["ContinuousParameter", "DiscreteParameter", "ParameterSpace", "Params"]


@dataclass(frozen=True)
class ContinuousParameter:
    """A real-valued parameter with a physical range.

    Parameters
    ----------
    name : str
    low, high : float
        The closed range ``[low, high]``, ``low < high``; it maps linearly onto [0, 1].
    unit : str
        Physical unit for display (``"deg"``, ``"count"``, ``""`` for scene units).
    default : float, optional
        Defaults to the middle of the range.
    description : str
    integer : bool, optional
        The shape uses the value rounded to an integer (a count); defaults to ``unit == "count"``.
        Samples are drawn as integers, each equally likely, so a training label is the value the
        shape was built with (a value inside a rounding bin cannot be read off the shape).
    visible : bool
        False where the rule set's sketch views cannot show the parameter at all (a pendant's
        thickness in its front view): a network can only guess its mean, so evaluations report
        the error over the visible parameters beside the error over all of them, and a user sets
        it with a slider.
    """

    name: str
    low: float
    high: float
    unit: str = ""
    default: float | None = None
    description: str = ""
    integer: bool | None = None
    visible: bool = True

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError("a parameter needs a non-empty name", field="name")
        low, high = float(self.low), float(self.high)
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise InputError(f"needs finite low < high, got [{self.low}, {self.high}]", field=self.name)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        d = (low + high) / 2 if self.default is None else float(self.default)
        if not low <= d <= high:
            raise InputError(f"default {d} outside [{low}, {high}]", field=self.name)
        object.__setattr__(self, "default", d)
        integer = self.unit == "count" if self.integer is None else bool(self.integer)
        object.__setattr__(self, "integer", integer)
        if integer and not (low.is_integer() and high.is_integer()):
            raise InputError(f"an integer parameter needs integer bounds, got [{low}, {high}]",
                             field=self.name)

    def built_value(self, value: float) -> float:
        """The value the shape is built with: rounded (and clipped) for an integer parameter."""
        if not self.integer:
            return float(value)
        return float(min(max(round(float(value)), self.low), self.high))

    def from_uniform(self, u: float) -> float:
        """Map a uniform sample ``u`` in [0, 1] to a value: linear, or for an integer parameter
        one of its integers, each equally likely (even bins)."""
        if not self.integer:
            return self.low + float(u) * (self.high - self.low)
        n = int(self.high - self.low) + 1
        return self.low + min(int(float(u) * n), n - 1)

    def to_dict(self) -> dict:
        return {"name": self.name, "low": self.low, "high": self.high, "unit": self.unit,
                "default": self.default, "description": self.description,
                "integer": self.integer, "visible": self.visible}


@dataclass(frozen=True)
class DiscreteParameter:
    """A categorical parameter with named values; the first value is the default.

    Parameters
    ----------
    name : str
    values : tuple of str
        At least one, all distinct.
    description : str
    """

    name: str
    values: tuple[str, ...]
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError("a parameter needs a non-empty name", field="name")
        values = tuple(str(v) for v in self.values)
        if not values:
            raise InputError("needs at least one value", field=self.name)
        if len(set(values)) != len(values):
            raise InputError(f"values repeat: {values}", field=self.name)
        object.__setattr__(self, "values", values)

    @property
    def default(self) -> str:
        return self.values[0]

    def index(self, value: str) -> int:
        """Position of ``value`` in :attr:`values`; :class:`InputError` listing them when absent."""
        try:
            return self.values.index(value)
        except ValueError:
            raise InputError(f"unknown value {value!r}; choose one of {', '.join(self.values)}",
                             field=self.name) from None

    def to_dict(self) -> dict:
        return {"name": self.name, "values": list(self.values), "description": self.description}


@dataclass(frozen=True)
class ParameterSpace:
    """Continuous and discrete parameters of a rule set, and which continuous ones apply when.

    Parameters
    ----------
    continuous : sequence of ContinuousParameter
    discrete : sequence of DiscreteParameter
    applies : mapping, optional
        Key (a discrete value, ``"param=value"``, or a tuple combination) -> names of the continuous
        parameters it enables; see the module docstring. Unmentioned parameters apply always.
    exclude : sequence of tuples, optional
        Discrete combinations (one value per discrete parameter, in order) that are not valid
        shapes. :meth:`combinations`, :meth:`combination_index`, :meth:`validate` and
        :meth:`sample` only ever see the valid ones (jewelry: 16 - 3 = 13 combinations).

    Examples
    --------
    >>> space = ParameterSpace(
    ...     [ContinuousParameter("height", 0.5, 2.0), ContinuousParameter("neck", 0.0, 0.3)],
    ...     [DiscreteParameter("type", ("vase", "bowl"))],
    ...     applies={"vase": {"neck"}})
    >>> space.mask({"type": "bowl"}).tolist()
    [True, False]
    """

    continuous: tuple[ContinuousParameter, ...]
    discrete: tuple[DiscreteParameter, ...] = ()
    applies: Mapping = field(default_factory=dict)
    exclude: tuple = ()

    def __post_init__(self):
        cont, disc = tuple(self.continuous), tuple(self.discrete)
        for p in cont:
            if not isinstance(p, ContinuousParameter):
                raise InputError(f"expected a ContinuousParameter, got {type(p).__name__}", field="continuous")
        for p in disc:
            if not isinstance(p, DiscreteParameter):
                raise InputError(f"expected a DiscreteParameter, got {type(p).__name__}", field="discrete")
        names = [p.name for p in cont] + [p.name for p in disc]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"parameter names repeat: {dup}", field="parameters")
        object.__setattr__(self, "continuous", cont)
        object.__setattr__(self, "discrete", disc)
        cindex = {p.name: i for i, p in enumerate(cont)}
        # Normalize applies keys to frozensets of (discrete name, value) pairs.
        rules: dict[frozenset, frozenset] = {}
        for key, enabled in dict(self.applies).items():
            pairs = self._key_pairs(key)
            enabled = {enabled} if isinstance(enabled, str) else set(enabled)
            unknown = sorted(enabled - cindex.keys())
            if unknown:
                raise InputError(f"names unknown continuous parameters {unknown}", field=f"applies[{key!r}]")
            rules[pairs] = rules.get(pairs, frozenset()) | frozenset(enabled)
        object.__setattr__(self, "_rules", rules)
        object.__setattr__(self, "_cindex", cindex)
        gated = set().union(*rules.values()) if rules else set()
        object.__setattr__(self, "_shared", np.array([p.name not in gated for p in cont], dtype=bool))
        object.__setattr__(self, "_low", np.array([p.low for p in cont], dtype=np.float64))
        object.__setattr__(self, "_high", np.array([p.high for p in cont], dtype=np.float64))
        object.__setattr__(self, "_mask_cache", {})
        excluded = []
        for combo in self.exclude:
            combo = tuple(combo)
            self._key_pairs(combo)  # InputError for a wrong length or an unknown value
            excluded.append(combo)
        object.__setattr__(self, "exclude", tuple(excluded))
        names = [p.name for p in disc]
        valid = [dict(zip(names, vals)) for vals in itertools.product(*(p.values for p in disc))
                 if vals not in set(excluded)]
        if not valid:
            raise InputError("every discrete combination is excluded", field="exclude")
        object.__setattr__(self, "_combinations", valid)
        object.__setattr__(self, "_combination_ids", {tuple(c.values()): i for i, c in enumerate(valid)})

    # ----------------------------------------------------------------- structure
    def _key_pairs(self, key) -> frozenset:
        disc = self.discrete
        if isinstance(key, tuple):
            if len(key) != len(disc):
                raise InputError(f"a combination needs {len(disc)} values, got {len(key)}", field=f"applies[{key!r}]")
            for p, v in zip(disc, key):
                p.index(v)
            return frozenset((p.name, v) for p, v in zip(disc, key))
        if not isinstance(key, str):
            raise InputError("keys are a value name, 'param=value' or a tuple of values", field=f"applies[{key!r}]")
        if "=" in key:
            pname, value = key.split("=", 1)
            match = [p for p in disc if p.name == pname]
            if not match:
                raise InputError(f"unknown discrete parameter {pname!r}", field=f"applies[{key!r}]")
            match[0].index(value)
            return frozenset({(pname, value)})
        owners = [p for p in disc if key in p.values]
        if not owners:
            choices = ", ".join(v for p in disc for v in p.values)
            raise InputError(f"no discrete parameter has the value {key!r} (values: {choices})",
                             field=f"applies[{key!r}]")
        if len(owners) > 1:
            raise InputError(f"value {key!r} is ambiguous; write 'param=value'", field=f"applies[{key!r}]")
        return frozenset({(owners[0].name, key)})

    @property
    def continuous_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.continuous)

    @property
    def discrete_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.discrete)

    @property
    def num_continuous(self) -> int:
        return len(self.continuous)

    @property
    def num_discrete_values(self) -> int:
        """Total number of discrete values over all discrete parameters (Table 2.1's 'classes')."""
        return sum(len(p.values) for p in self.discrete)

    @property
    def num_discrete_combinations(self) -> int:
        """Number of valid combinations of discrete values (1 when there is no discrete parameter)."""
        return len(self._combinations)

    def combinations(self) -> list[dict]:
        """The valid combinations of discrete values, ``[{discrete name: value}, ...]``, in
        row-major order with the excluded ones left out."""
        return [dict(c) for c in self._combinations]

    def is_excluded(self, discrete_values: Mapping) -> bool:
        """Whether the discrete values in ``discrete_values`` form an excluded combination."""
        return tuple(discrete_values.get(p.name) for p in self.discrete) in set(self.exclude)

    def combination_index(self, params: Mapping) -> int:
        """Position of the discrete combination of ``params`` in :meth:`combinations` (a class id)."""
        key = []
        for p in self.discrete:
            if p.name not in params:
                raise InputError("missing discrete parameter", field=p.name)
            p.index(params[p.name])
            key.append(params[p.name])
        self._check_not_excluded(params)
        return self._combination_ids[tuple(key)]

    def _check_not_excluded(self, params: Mapping) -> None:
        if self.exclude and self.is_excluded(params):
            combo = ", ".join(f"{p.name}={params[p.name]}" for p in self.discrete)
            raise InputError(f"the combination {combo} is excluded; valid combinations: "
                             f"{len(self._combinations)}", field="/".join(self.discrete_names))

    def discrete_indices(self, params: Mapping) -> np.ndarray:
        """(R,) int64: the index of each discrete parameter's value."""
        out = []
        for p in self.discrete:
            if p.name not in params:
                raise InputError("missing discrete parameter", field=p.name)
            out.append(p.index(params[p.name]))
        return np.array(out, dtype=np.int64)

    def parameter(self, name: str) -> ContinuousParameter | DiscreteParameter:
        for p in self.continuous + self.discrete:
            if p.name == name:
                return p
        raise InputError(f"unknown parameter; choose one of {', '.join(self.continuous_names + self.discrete_names)}",
                         field=name)

    # ----------------------------------------------------------------- masks
    def mask(self, discrete_values: Mapping) -> np.ndarray:
        """(C,) bool: which continuous parameters apply for these discrete values (delta of Eq. 2.4).

        ``discrete_values`` may be a whole ``Params`` dict; only discrete names are read.
        """
        chosen = []
        for p in self.discrete:
            if p.name not in discrete_values:
                raise InputError("missing discrete parameter", field=p.name)
            v = discrete_values[p.name]
            p.index(v)
            chosen.append((p.name, v))
        key = frozenset(chosen)
        cached = self._mask_cache.get(key)
        if cached is None:
            m = self._shared.copy()
            for pairs, enabled in self._rules.items():
                if pairs <= key:
                    for n in enabled:
                        m[self._cindex[n]] = True
            m.setflags(write=False)
            self._mask_cache[key] = cached = m
        return cached.copy()

    def applicable(self, discrete_values: Mapping) -> tuple[str, ...]:
        """Names of the continuous parameters that apply for these discrete values."""
        m = self.mask(discrete_values)
        return tuple(n for n, on in zip(self.continuous_names, m) if on)

    # ----------------------------------------------------------------- values
    def default(self) -> Params:
        """Every parameter at its default (range middle unless given; first discrete value)."""
        out: Params = {p.name: p.default for p in self.continuous}
        out.update({p.name: p.default for p in self.discrete})
        return out

    def validate(self, params: Mapping) -> Params:
        """Check a complete parameter set and return it as a fresh ``dict`` of floats and strings.

        Raises :class:`InputError` naming the parameter, the value and the allowed range or values
        for a missing, unknown, non-finite or out-of-range entry. Nothing is clipped.
        """
        if not isinstance(params, Mapping):
            raise InputError(f"expected a mapping of parameter names to values, got {type(params).__name__}",
                             field="params")
        known = set(self.continuous_names) | set(self.discrete_names)
        unknown = sorted(set(params) - known)
        if unknown:
            raise InputError(f"unknown parameter(s) {unknown}; known: {', '.join(sorted(known))}",
                             field=str(unknown[0]))
        out: Params = {}
        for p in self.continuous:
            if p.name not in params:
                raise InputError(f"missing (range [{p.low:g}, {p.high:g}] {p.unit})".rstrip(), field=p.name)
            v = params[p.name]
            if isinstance(v, (bool, str)) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise InputError(f"expected a number, got {v!r}", field=p.name)
            v = float(v)
            if not math.isfinite(v) or not p.low <= v <= p.high:
                raise InputError(f"value {v:g} outside range [{p.low:g}, {p.high:g}] {p.unit}".rstrip(),
                                 field=p.name)
            out[p.name] = v
        for p in self.discrete:
            if p.name not in params:
                raise InputError(f"missing (one of {', '.join(p.values)})", field=p.name)
            v = params[p.name]
            if not isinstance(v, str):
                raise InputError(f"expected a value name, got {v!r}", field=p.name)
            p.index(v)
            out[p.name] = v
        self._check_not_excluded(out)
        return out

    def with_defaults(self, partial: Mapping) -> Params:
        """Fill the parameters ``partial`` does not name with their defaults, then validate."""
        full = self.default()
        full.update(partial)
        return self.validate(full)

    def sample(self, rng: np.random.Generator | int | None = None, discrete_values: Mapping | None = None) -> Params:
        """One uniform random parameter set; ``discrete_values`` fixes some or all discrete choices."""
        rng = np.random.default_rng(rng)
        out = self.from_uniform(rng.random(self.num_continuous))
        fixed = dict(discrete_values or {})
        unknown = sorted(set(fixed) - set(self.discrete_names) - set(self.continuous_names))
        if unknown:
            raise InputError(f"unknown discrete parameter(s) {unknown}", field="discrete_values")
        for name, value in fixed.items():
            if name in self.discrete_names:
                self.parameter(name).index(value)
        # continuous names in discrete_values (a whole Params) are ignored
        pinned = {n: v for n, v in fixed.items() if n in self.discrete_names}
        combos = [c for c in self._combinations if all(c[n] == v for n, v in pinned.items())]
        if not combos:
            self._check_not_excluded({**{p.name: None for p in self.discrete}, **pinned})
        out.update(combos[int(rng.integers(len(combos)))] if self.discrete else {})
        return out

    def visible(self) -> np.ndarray:
        """(C,) bool: which continuous parameters a sketch can show (:attr:`ContinuousParameter.visible`)."""
        return np.array([p.visible for p in self.continuous], bool)

    def from_uniform(self, vec, discrete_values: Mapping | None = None) -> Params:
        """(C,) uniform samples in [0, 1] -> parameters (:meth:`ContinuousParameter.from_uniform`:
        linear, integers equally likely for integer parameters)."""
        out = self.denormalize(vec, discrete_values)
        for p, u in zip(self.continuous, np.asarray(vec, np.float64)):
            if p.integer:
                out[p.name] = p.from_uniform(u)
        return out

    def normalize(self, params: Mapping) -> np.ndarray:
        """(C,) float64 in [0, 1]: continuous values mapped linearly from their ranges.

        Parameters that do not apply keep their (meaningless) normalized value; use :meth:`mask`.
        """
        vals = np.empty(self.num_continuous, dtype=np.float64)
        for i, p in enumerate(self.continuous):
            if p.name not in params:
                raise InputError("missing continuous parameter", field=p.name)
            vals[i] = float(params[p.name])
        return (vals - self._low) / (self._high - self._low)

    def denormalize(self, vec, discrete_values: Mapping | None = None) -> Params:
        """Inverse of :meth:`normalize`: (C,) values in [0, 1] -> ``{name: float}`` in physical units.

        Values outside [0, 1] raise :class:`InputError` (a network output must be clipped by the
        caller, knowingly). ``discrete_values`` are copied into the result when given.
        """
        v = np.asarray(vec, dtype=np.float64)
        if v.shape != (self.num_continuous,):
            raise InputError(f"expected shape ({self.num_continuous},), got {v.shape}", field="vec")
        bad = ~(np.isfinite(v) & (v >= 0.0) & (v <= 1.0))
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"normalized value {v[i]} outside [0, 1]", field=self.continuous[i].name)
        phys = self._low + v * (self._high - self._low)
        out: Params = {p.name: float(min(max(x, p.low), p.high)) for p, x in zip(self.continuous, phys)}
        if discrete_values:
            for p in self.discrete:
                if p.name in discrete_values:
                    out[p.name] = p.values[p.index(discrete_values[p.name])]
        return out

    # ----------------------------------------------------------------- JSON
    def to_dict(self) -> dict:
        applies = []
        for pairs, enabled in self._rules.items():
            applies.append({"when": dict(sorted(pairs)), "enables": sorted(enabled)})
        return {"continuous": [p.to_dict() for p in self.continuous],
                "discrete": [p.to_dict() for p in self.discrete],
                "applies": applies,
                "exclude": [list(c) for c in self.exclude]}

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Mapping) -> "ParameterSpace":
        try:
            cont = [ContinuousParameter(**d) for d in data["continuous"]]
            disc = [DiscreteParameter(d["name"], tuple(d["values"]), d.get("description", ""))
                    for d in data.get("discrete", [])]
            order = [p.name for p in disc]
            applies: dict = {}
            for rule in data.get("applies", []):
                when = rule["when"]
                if len(when) == len(order) and len(order) > 1:
                    key = tuple(when[n] for n in order)
                else:
                    (n, v), = when.items()
                    key = f"{n}={v}"
                applies[key] = set(rule["enables"])
            exclude = tuple(tuple(c) for c in data.get("exclude", []))
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"not a parameter space description ({exc})", field="json") from None
        return cls(cont, disc, applies, exclude)

    @classmethod
    def from_json(cls, text: str) -> "ParameterSpace":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"invalid JSON: {exc}", field="json") from None
        return cls.from_dict(data)

    def __eq__(self, other) -> bool:
        if not isinstance(other, ParameterSpace):
            return NotImplemented
        return (self.continuous == other.continuous and self.discrete == other.discrete
                and self._rules == other._rules and set(self.exclude) == set(other.exclude))

    def __hash__(self):
        return hash((self.continuous, self.discrete))
