"""Request and response bodies of the JSON API (pydantic models; they make the OpenAPI schema).

Size limits that depend on :class:`~shapefam.web.settings.WebSettings` (stroke and point counts,
canvas size, k) are checked in :mod:`shapefam.web.api`; the models hold the fixed rules.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictStr

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Point = Annotated[list[FiniteFloat], Field(min_length=2, max_length=2, description="[x, y] in canvas pixels")]
Stroke = Annotated[list[Point], Field(min_length=1, description="a polyline of canvas points")]
ParamValue = Union[Annotated[StrictFloat, Field(allow_inf_nan=False)], StrictStr]


class _Strict(BaseModel):
    # strict: no silent conversions ("3" is not 3, true is not 1.0); unknown fields are errors
    model_config = ConfigDict(extra="forbid", strict=True)


class ErrorBody(BaseModel):
    """Every 4xx / 5xx answer: what is wrong and, when known, which field."""

    error: str
    field: str | None = None


class StrokeSuggestRequest(_Strict):
    """A sketch as stroke polylines in canvas pixel coordinates (x right, y down)."""

    ruleset: str = Field(description="rule set name, see GET /api/rulesets")
    strokes: list[Stroke] = Field(min_length=1, description="strokes, each a list of [x, y] points")
    canvas: Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=2, max_length=2)] = Field(
        description="[width, height] of the drawing canvas in pixels")
    stroke_width: FiniteFloat = Field(3.0, gt=0, le=64, description="pen width in canvas pixels")
    k: int = Field(3, ge=1, description="how many suggestions")
    fit: int = Field(0, ge=0, description="fit the suggestions to the sketch with up to this many "
                     "drawings each and re-rank them by drawing distance (0: off; slow: seconds)")
    refine: int = Field(0, ge=0, description="refine the suggestions' continuous parameters with "
                        "this many steps of the rule set's refiner (0: off; ~0.1 s a step and "
                        "suggestion); see has_refiner")


class SuggestionOut(BaseModel):
    rank: int
    probability: float
    discrete: dict[str, str]
    params: dict[str, ParamValue]
    continuous_normalized: list[float]
    applicable: list[str] = Field(description="continuous parameters that apply to this choice")
    mesh_id: str
    mesh_url: str = Field(description="GET this URL for the suggestion's GLB")
    drawing_distance: float | None = Field(None, description="with fit: chamfer distance of the "
                                           "suggestion's drawing to the sketch (fraction of the side)")


class SuggestResponse(BaseModel):
    ruleset: str
    suggestions: list[SuggestionOut]
    elapsed_ms: float


class BuildRequest(_Strict):
    """A complete parameter set of one rule set (see GET /api/rulesets/{name})."""

    ruleset: str
    params: dict[str, ParamValue]
    seed: int = Field(0, ge=0, le=2**31 - 1)
    format: Literal["glb", "obj", "stl"] = "glb"
    response: Literal["file", "json"] = Field(
        "file", description="'file': the mesh bytes; 'json': {mesh_id, mesh_url}")


class BuildResponse(BaseModel):
    ruleset: str
    mesh_id: str
    mesh_url: str
    format: str
    bytes: int


class RulesetSummary(BaseModel):
    name: str
    dimension: int
    has_model: bool
    untrained: bool = Field(False, description="the model is a randomly initialised network")
    fit_recommended: bool = Field(True, description="fitting suggestions to the sketch is offered "
                                  "for this rule set (off where it fails for a structural reason)")
    has_refiner: bool = Field(False, description="a refiner is shipped for this rule set "
                              "(the suggest request's refine)")
    num_continuous: int
    discrete: dict[str, list[str]]


class RulesetDetail(RulesetSummary):
    space: dict = Field(description="ParameterSpace.to_dict(): continuous, discrete, applies")
    default: dict[str, ParamValue]
    parts: list[str]
