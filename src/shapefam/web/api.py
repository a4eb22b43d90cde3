"""The JSON API: rule sets and their parameter spaces, suggestions from a sketch, mesh files.

Every bad input answers 4xx with ``{"error": ..., "field": ...}`` (see :mod:`shapefam.web.errors`);
CPU work runs in a bounded thread pool under the request time-out (504 past it).
"""
from __future__ import annotations

import io
import re
import time

import numpy as np
from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse
from PIL import Image, UnidentifiedImageError
from pydantic import ValidationError

from shapefam.errors import InputError
from shapefam.sketch2pm.fit import fit_recommended
from shapefam.sketch2pm.preprocess import draft_jpeg, input_bound
from shapefam.sketch2pm.suggest import rasterize_strokes
from shapefam.web.context import WebContext
from shapefam.web.errors import NotFound, validation_error
from shapefam.web.meshes import FORMATS, MEDIA_TYPES
from shapefam.web.schemas import (BuildRequest, BuildResponse, ErrorBody, RulesetDetail, RulesetSummary,
                                  StrokeSuggestRequest, SuggestResponse)

router = APIRouter(prefix="/api")
IMAGE_FORMATS = ("PNG", "JPEG", "WEBP")
_MESH_NAME = re.compile(r"^([0-9a-f]{20})\.(glb|obj|stl)$")
_ERRORS = {code: {"model": ErrorBody} for code in (400, 404, 413, 415, 422, 504)}


def _ctx(request: Request) -> WebContext:
    return request.app.state.ctx


def _summary(ctx: WebContext, name: str) -> dict:
    rs = ctx.ruleset(name)
    return {"name": name, "dimension": int(rs.dimension), "has_model": ctx.has_model(name),
            "untrained": ctx.is_untrained(name),
            "fit_recommended": fit_recommended(rs),
            "has_refiner": _has_refiner(name),
            "num_continuous": rs.space.num_continuous,
            "discrete": {p.name: list(p.values) for p in rs.space.discrete}}


@router.get("/rulesets", response_model=list[RulesetSummary], summary="List the served rule sets")
def list_rulesets(request: Request):
    ctx = _ctx(request)
    return [_summary(ctx, n) for n in ctx.rulesets]


@router.get("/rulesets/{name}", response_model=RulesetDetail, responses=_ERRORS,
            summary="One rule set's parameter space")
def ruleset_detail(name: str, request: Request):
    ctx = _ctx(request)
    if name not in ctx.rulesets:
        raise NotFound(f"unknown rule set {name!r}; choose one of {', '.join(ctx.rulesets)}", field="name")
    rs = ctx.rulesets[name]
    return {**_summary(ctx, name), "space": rs.space.to_dict(), "default": rs.space.default(),
            "parts": list(rs.parts)}


# --------------------------------------------------------------------------------- suggest
_SUGGEST_BODIES = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": StrokeSuggestRequest.model_json_schema()},
            "multipart/form-data": {"schema": {
                "type": "object", "required": ["ruleset", "image"],
                "properties": {
                    "ruleset": {"type": "string"},
                    "k": {"type": "integer", "minimum": 1, "default": 3},
                    "fit": {"type": "integer", "minimum": 0, "default": 0,
                            "description": "fit the suggestions to the sketch (drawings each)"},
                    "refine": {"type": "integer", "minimum": 0, "default": 0,
                               "description": "refining steps of the rule set's refiner"},
                    "image": {"type": "string", "format": "binary",
                              "description": "PNG, JPEG or WebP drawing, dark ink on light paper"}}}},
        },
    }
}


def _check_strokes(req: StrokeSuggestRequest, ctx: WebContext) -> None:
    s = ctx.settings
    w, h = req.canvas
    if w > s.max_canvas_side or h > s.max_canvas_side:
        raise InputError(f"canvas {w}x{h} is larger than {s.max_canvas_side} pixels a side", field="canvas")
    if len(req.strokes) > s.max_strokes:
        raise InputError(f"{len(req.strokes)} strokes; at most {s.max_strokes}", field="strokes")
    total = sum(len(st) for st in req.strokes)
    if total > s.max_points:
        raise InputError(f"{total} points; at most {s.max_points} over all strokes", field="strokes")
    for i, stroke in enumerate(req.strokes):
        for j, (x, y) in enumerate(stroke):
            if not (0 <= x <= w and 0 <= y <= h):
                raise InputError(f"point ({x:g}, {y:g}) lies outside the {w}x{h} canvas",
                                 field=f"strokes.{i}.{j}")
    _check_k(req.k, ctx)
    _check_fit(req.fit, ctx)
    _check_refine(req.refine, ctx)


def _check_k(k: int, ctx: WebContext) -> None:
    if k > ctx.settings.max_k:
        raise InputError(f"k={k}; at most {ctx.settings.max_k}", field="k")


def _has_refiner(name: str) -> bool:
    from shapefam.sketch2pm.refine import shipped_refiner

    try:
        shipped_refiner(name)
    except InputError:
        return False
    return True


def _check_refine(steps: int, ctx: WebContext) -> None:
    if steps > ctx.settings.max_refine_steps:
        raise InputError(f"refine={steps}; at most {ctx.settings.max_refine_steps} steps", field="refine")


def _check_fit(fit: int, ctx: WebContext) -> None:
    if fit > ctx.settings.max_fit_evaluations:
        raise InputError(f"fit={fit}; at most {ctx.settings.max_fit_evaluations} drawings per suggestion",
                         field="fit")


def _decode_image(data: bytes, ctx: WebContext, max_side: int | None = None) -> Image.Image:
    """The upload as a decoded image; a JPEG larger than ``max_side`` (the side the network's
    preprocessing reads at, ``input_bound``) decoded at its decoder's reduced scale, as
    ``shapefam suggest photo.jpg`` decodes it."""
    if not data:
        raise InputError("the uploaded image is empty", field="image")
    try:
        img = Image.open(io.BytesIO(data))
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"not a readable image ({type(exc).__name__})", field="image") from None
    if img.format not in IMAGE_FORMATS:
        raise InputError(f"image format {img.format}; upload {', '.join(IMAGE_FORMATS)}", field="image")
    side = ctx.settings.max_image_side
    if img.width > side or img.height > side:  # checked from the header, before decoding pixels
        raise InputError(f"image is {img.width}x{img.height}; at most {side} pixels a side", field="image")
    if max_side is not None:
        draft_jpeg(img, max_side)
    try:
        img.load()
    except (OSError, ValueError, Image.DecompressionBombError) as exc:
        raise InputError(f"the image data is damaged ({exc})", field="image") from None
    return img


async def _parse_suggest(request: Request, ctx: WebContext) -> tuple[str, str, dict]:
    """-> (ruleset, kind, kwargs) where kind is 'strokes' or 'image'."""
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype == "application/json":
        body = await request.body()
        try:
            req = StrokeSuggestRequest.model_validate_json(body)
        except ValidationError as exc:
            raise validation_error(exc) from None
        _check_strokes(req, ctx)
        return req.ruleset, "strokes", {"strokes": [np.asarray(st, dtype=np.float64) for st in req.strokes],
                                        "canvas_size": (int(req.canvas[0]), int(req.canvas[1])),
                                        "stroke_width": float(req.stroke_width), "k": int(req.k),
                                        "fit": int(req.fit), "refine": int(req.refine)}
    if ctype == "multipart/form-data":
        form = await request.form(max_files=1, max_fields=6, max_part_size=64 * 1024)
        try:
            ruleset = form.get("ruleset")
            if not isinstance(ruleset, str) or not ruleset:
                raise InputError("missing form field", field="ruleset")
            k_text = form.get("k", "3")
            if not isinstance(k_text, str) or not re.fullmatch(r"\s*\d{1,3}\s*", k_text) or int(k_text) < 1:
                raise InputError(f"expected a whole number >= 1, got {k_text!r}", field="k")
            k = int(k_text)
            _check_k(k, ctx)
            fit_text = form.get("fit", "0")
            if not isinstance(fit_text, str) or not re.fullmatch(r"\s*\d{1,4}\s*", fit_text):
                raise InputError(f"expected a whole number >= 0, got {fit_text!r}", field="fit")
            fit = int(fit_text)
            _check_fit(fit, ctx)
            refine_text = form.get("refine", "0")
            if not isinstance(refine_text, str) or not re.fullmatch(r"\s*\d{1,2}\s*", refine_text):
                raise InputError(f"expected a whole number >= 0, got {refine_text!r}", field="refine")
            refine = int(refine_text)
            _check_refine(refine, ctx)
            upload = form.get("image")
            if upload is None or isinstance(upload, str):
                raise InputError("missing file field (a PNG, JPEG or WebP drawing)", field="image")
            data = await upload.read()
        finally:
            await form.close()
        return ruleset, "image", {"data": data, "k": k, "fit": fit, "refine": refine}
    raise InputError(f"content type {ctype or 'none'}: send application/json strokes or a "
                     "multipart/form-data image upload", field="content-type")


def _suggestion_json(ctx: WebContext, ruleset: str, s) -> dict:
    space = ctx.ruleset(ruleset).space
    params = space.validate(s.params)
    key = ctx.meshes.remember(ruleset, params, 0)
    return {"rank": int(s.rank), "probability": float(s.probability),
            "discrete": {k: str(v) for k, v in s.discrete.items()}, "params": params,
            "continuous_normalized": [float(v) for v in np.asarray(s.continuous_normalized).ravel()],
            "applicable": list(space.applicable(params)), "mesh_id": key,
            "mesh_url": f"/api/meshes/{key}.glb",
            "drawing_distance": getattr(s, "drawing_distance", None)}


@router.post("/suggest", response_model=SuggestResponse, responses=_ERRORS, openapi_extra=_SUGGEST_BODIES,
             summary="Ranked parameter suggestions for a sketch (strokes JSON or an image upload)")
async def suggest(request: Request):
    ctx = _ctx(request)
    t0 = time.perf_counter()
    ruleset, kind, kw = await _parse_suggest(request, ctx)
    ctx.ruleset(ruleset)

    def work():  # in the pool: loading a model on first use and decoding an image block too
        sug = ctx.suggester(ruleset)
        if kind == "strokes" and not kw["fit"] and not kw["refine"]:
            return sug.suggest_strokes(kw["strokes"], kw["canvas_size"], stroke_width=kw["stroke_width"], k=kw["k"])
        if kind == "strokes":  # fit and refine compare drawings: they need the sketch as an image
            image = rasterize_strokes(kw["strokes"], kw["canvas_size"], kw["stroke_width"])
        else:
            image = _decode_image(kw["data"], ctx, input_bound(sug.predictor.spec.image_size))
        result = sug.suggest(image, k=kw["k"])
        if kw["refine"]:  # (the ray caster: pool threads cannot use the EGL context, below)
            result = sug.refine(image, result, kw["refine"], backend="embree")
        if kw["fit"]:
            from shapefam.sketch2pm.fit import FitConfig

            # pool threads cannot use the EGL context (it is the first renderer's thread's);
            # the ray caster draws the same lines from any thread
            result = sug.fit(image, result, FitConfig(max_evaluations=kw["fit"]), backend="embree")
        return result

    result = await ctx.run(work)
    out = [_suggestion_json(ctx, ruleset, s) for s in result]
    return {"ruleset": ruleset, "suggestions": out, "elapsed_ms": (time.perf_counter() - t0) * 1e3}


# --------------------------------------------------------------------------------- meshes
def _file_response(data: bytes, fmt: str, filename: str, download: bool) -> Response:
    headers = {"Cache-Control": "private, max-age=600"}
    if download:
        headers["Content-Disposition"] = f'attachment; filename="{filename}"'
    return Response(content=data, media_type=MEDIA_TYPES[fmt], headers=headers)


@router.post("/build", responses={200: {"content": {t: {} for t in MEDIA_TYPES.values()},
                                        "model": BuildResponse, "description": "mesh bytes or JSON"},
                                  **_ERRORS},
             summary="Build a mesh from a complete parameter set")
async def build(req: BuildRequest, request: Request):
    ctx = _ctx(request)
    params = ctx.ruleset(req.ruleset).space.validate(req.params)
    key, data = await ctx.run(ctx.meshes.file, req.ruleset, params, req.seed, req.format)
    if req.response == "json":
        return JSONResponse({"ruleset": req.ruleset, "mesh_id": key, "format": req.format,
                             "mesh_url": f"/api/meshes/{key}.{req.format}", "bytes": len(data)})
    return _file_response(data, req.format, f"{req.ruleset}-{key}.{req.format}", download=True)


@router.get("/meshes/{name}", responses={200: {"content": {t: {} for t in MEDIA_TYPES.values()}}, **_ERRORS},
            response_class=Response, summary="The mesh behind a suggestion or build id")
async def mesh_file(name: str, request: Request, download: bool = False):
    ctx = _ctx(request)
    m = _MESH_NAME.match(name)
    if not m:
        raise NotFound(f"expected <20 hex digit id>.<{'|'.join(FORMATS)}>, got {name!r}", field="name")
    key, fmt = m.groups()
    try:
        ruleset, params, seed = ctx.meshes.lookup(key)
    except KeyError:
        raise NotFound("unknown or expired mesh id; POST /api/build with the parameters instead",
                       field="name") from None
    _, data = await ctx.run(ctx.meshes.file, ruleset, params, seed, fmt)
    return _file_response(data, fmt, f"{ruleset}-{key}.{fmt}", download)


@router.get("/health", summary="Liveness and what is loaded")
def health(request: Request):
    from shapefam import __version__

    ctx = _ctx(request)
    return {"status": "ok", "version": __version__,
            "rulesets": {n: {"has_model": ctx.has_model(n)} for n in ctx.rulesets}}
