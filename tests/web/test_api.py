"""The JSON API against real Suggesters (untrained networks): answers agree with direct library
calls, meshes round-trip through GLB / OBJ / STL, and every bad input is a 4xx JSON error."""
from __future__ import annotations

import io
import json
import re
import time

import numpy as np
import pytest
import trimesh
from PIL import Image

from shapefam.procedural import get_ruleset
from shapefam.sketch2pm.suggest import rasterize_strokes

STROKES = [[[120, 80], [110, 200], [140, 380], [256, 430], [372, 380], [402, 200], [392, 80]],
           [[120, 80], [392, 80]]]
CANVAS = [512, 512]


def _strokes_body(**over):
    body = {"ruleset": "containers", "strokes": STROKES, "canvas": CANVAS, "stroke_width": 4.0, "k": 3}
    body.update(over)
    return body


def _png(arr) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def _load_mesh(data: bytes, fmt: str) -> trimesh.Trimesh:
    loaded = trimesh.load(io.BytesIO(data), file_type=fmt, process=False)
    return loaded.to_mesh() if isinstance(loaded, trimesh.Scene) else loaded


def _assert_error(res, status, field=None):
    assert res.status_code == status, res.text
    assert res.headers["content-type"].startswith("application/json")
    body = res.json()
    assert set(body) == {"error", "field"} and isinstance(body["error"], str) and body["error"]
    if field is not None:
        assert body["field"] == field, body
    return body


# ----------------------------------------------------------------------------- rule sets
def test_rulesets_list_and_detail(client):
    res = client.get("/api/rulesets")
    assert res.status_code == 200
    listed = {r["name"]: r for r in res.json()}
    assert set(listed) == {"containers", "jewelry", "trees"}
    for name, r in listed.items():
        rs = get_ruleset(name)
        assert r["has_model"] is True and r["untrained"] is True
        assert r["dimension"] == rs.dimension
        assert r["num_continuous"] == rs.space.num_continuous
        assert r["discrete"] == {p.name: list(p.values) for p in rs.space.discrete}
        assert r["fit_recommended"] is (name != "trees")  # measured worse for trees
    detail = client.get("/api/rulesets/jewelry").json()
    rs = get_ruleset("jewelry")
    assert detail["space"] == json.loads(rs.space.to_json())
    assert rs.space.validate(detail["default"]) == rs.space.default()
    assert detail["parts"] == list(rs.parts)


def test_unknown_ruleset_detail_is_404(client):
    body = _assert_error(client.get("/api/rulesets/teapots"), 404, "name")
    assert "containers" in body["error"]


# ----------------------------------------------------------------------------- suggest
def test_suggest_strokes_matches_the_library(client, untrained_suggesters):
    res = client.post("/api/suggest", json=_strokes_body())
    assert res.status_code == 200, res.text
    out = res.json()
    sug = untrained_suggesters["containers"]
    direct = sug.suggest_strokes([np.asarray(s, float) for s in STROKES], tuple(CANVAS), 4.0, k=3)
    got = out["suggestions"]
    assert [s["rank"] for s in got] == [1, 2, 3]
    probs = [s["probability"] for s in got]
    assert probs == sorted(probs, reverse=True) and 0 < sum(probs) <= 1 + 1e-9
    space = sug.ruleset.space
    for g, d in zip(got, direct):
        assert g["discrete"] == d.discrete
        assert g["params"] == pytest.approx(d.params)
        assert g["probability"] == pytest.approx(d.probability)
        assert g["continuous_normalized"] == pytest.approx(d.continuous_normalized.tolist())
        assert g["applicable"] == list(space.applicable(d.params))
        assert re.fullmatch(r"/api/meshes/[0-9a-f]{20}\.glb", g["mesh_url"])
        assert g["mesh_url"].split("/")[-1].split(".")[0] == g["mesh_id"]


def test_suggest_png_upload_matches_the_library(client, untrained_suggesters):
    img = rasterize_strokes([np.asarray(s, float) for s in STROKES], CANVAS, 4.0)
    res = client.post("/api/suggest", data={"ruleset": "jewelry", "k": "2"},
                      files={"image": ("sketch.png", _png(img), "image/png")})
    assert res.status_code == 200, res.text
    got = res.json()["suggestions"]
    direct = untrained_suggesters["jewelry"].suggest(img, k=2)
    assert len(got) == 2
    for g, d in zip(got, direct):
        assert g["discrete"] == d.discrete and g["params"] == pytest.approx(d.params)


def test_suggest_with_fit_reranks_like_the_library(client, untrained_suggesters):
    from shapefam.sketch2pm.fit import FitConfig

    res = client.post("/api/suggest", json=_strokes_body(k=2, fit=1))
    assert res.status_code == 200, res.text
    got = res.json()["suggestions"]
    sug = untrained_suggesters["containers"]
    img = rasterize_strokes([np.asarray(s, float) for s in STROKES], CANVAS, 4.0)
    direct = sug.fit(img, sug.suggest(img, k=2), FitConfig(max_evaluations=1))
    assert [g["discrete"] for g in got] == [d.discrete for d in direct]
    assert [g["drawing_distance"] for g in got] == pytest.approx([d.drawing_distance for d in direct])
    plain = client.post("/api/suggest", json=_strokes_body(k=2)).json()["suggestions"]
    assert all(g["drawing_distance"] is None for g in plain)
    # the same through an upload; too many drawings is a 400 naming the field
    up = client.post("/api/suggest", data={"ruleset": "containers", "k": "2", "fit": "1"},
                     files={"image": ("sketch.png", _png(img), "image/png")})
    assert up.status_code == 200 and [g["discrete"] for g in up.json()["suggestions"]] == [d.discrete for d in direct]
    _assert_error(client.post("/api/suggest", json=_strokes_body(fit=10_000)), 400, "fit")
    _assert_error(client.post("/api/suggest", data={"ruleset": "containers", "fit": "x"},
                              files={"image": ("sketch.png", _png(img), "image/png")}), 400, "fit")


def test_suggestion_mesh_is_the_built_shape_and_cached(client, app):
    s = client.post("/api/suggest", json=_strokes_body(ruleset="jewelry", k=1)).json()["suggestions"][0]
    builds = app.state.ctx.meshes.builds
    res = client.get(s["mesh_url"])
    assert res.status_code == 200 and res.headers["content-type"] == "model/gltf-binary"
    mesh = _load_mesh(res.content, "glb")
    shape = get_ruleset("jewelry").build(s["params"], seed=0)
    assert len(mesh.faces) == len(shape.mesh.faces)
    np.testing.assert_allclose(mesh.bounds, shape.mesh.bounds, atol=1e-5)
    assert app.state.ctx.meshes.builds == builds + 1
    again = client.get(s["mesh_url"])
    assert again.content == res.content and app.state.ctx.meshes.builds == builds + 1
    # another format of the same mesh reuses the built shape
    obj = client.get(s["mesh_url"].replace(".glb", ".obj") + "?download=1")
    assert obj.status_code == 200 and "attachment" in obj.headers["content-disposition"]
    assert app.state.ctx.meshes.builds == builds + 1


# ----------------------------------------------------------------------------- build
@pytest.mark.parametrize("fmt", ["glb", "obj", "stl"])
def test_build_formats_round_trip(client, fmt):
    rs = get_ruleset("containers")
    params = rs.space.sample(3)
    res = client.post("/api/build", json={"ruleset": "containers", "params": params, "seed": 1, "format": fmt})
    assert res.status_code == 200, res.text
    assert res.headers["content-disposition"].endswith(f'.{fmt}"')
    mesh = _load_mesh(res.content, fmt)
    shape = rs.build(params, seed=1)
    assert len(mesh.faces) == len(shape.mesh.faces)
    np.testing.assert_allclose(mesh.bounds, shape.mesh.bounds, atol=1e-4)


def test_build_json_gives_a_mesh_url(client):
    params = get_ruleset("trees").space.default()
    res = client.post("/api/build", json={"ruleset": "trees", "params": params, "response": "json"})
    assert res.status_code == 200
    body = res.json()
    assert body["format"] == "glb" and body["bytes"] > 0
    mesh = client.get(body["mesh_url"])
    assert mesh.status_code == 200 and len(mesh.content) == body["bytes"]


def test_glb_keeps_parts_apart(client):
    params = get_ruleset("trees").space.default()
    res = client.post("/api/build", json={"ruleset": "trees", "params": params})
    scene = trimesh.load(io.BytesIO(res.content), file_type="glb")
    shape = get_ruleset("trees").build(params)
    present = {shape.label_names[i] for i in np.unique(shape.labels)}
    assert set(scene.geometry) == present
    assert sum(len(g.faces) for g in scene.geometry.values()) == len(shape.mesh.faces)


# ----------------------------------------------------------------------------- bad input
BAD_STROKES = [
    ({"ruleset": "teapots"}, 400, "ruleset"),
    ({"strokes": []}, 422, "strokes"),
    ({"strokes": [[]]}, 422, "strokes.0"),
    ({"strokes": [[[1, 2, 3]]]}, 422, "strokes.0.0"),
    ({"strokes": [[["a", 2]]]}, 422, "strokes.0.0.0"),
    ({"strokes": [[[10, 10], [600, 10]]]}, 400, "strokes.0.1"),
    ({"canvas": [512]}, 422, "canvas"),
    ({"canvas": [0, 512]}, 422, "canvas.0"),
    ({"canvas": [100000, 512]}, 400, "canvas"),
    ({"stroke_width": -1}, 422, "stroke_width"),
    ({"k": 0}, 422, "k"),
    ({"k": 11}, 400, "k"),
    ({"k": "three"}, 422, "k"),
    ({"k": "3"}, 422, "k"),
    ({"strokes": [[[True, 2]]]}, 422, "strokes.0.0.0"),
    ({"colour": "red"}, 422, "colour"),
]


@pytest.mark.parametrize("change,status,field", BAD_STROKES)
def test_bad_stroke_requests(client, change, status, field):
    _assert_error(client.post("/api/suggest", json=_strokes_body(**change)), status, field)


def test_missing_field_and_non_finite_numbers(client):
    body = _strokes_body()
    del body["canvas"]
    _assert_error(client.post("/api/suggest", json=body), 422, "canvas")
    text = json.dumps(_strokes_body()).replace("[120, 80]", "[NaN, 80]", 1)
    _assert_error(client.post("/api/suggest", content=text, headers={"content-type": "application/json"}),
                  422, "strokes.0.0.0")


def test_malformed_json_and_wrong_content_type(client):
    _assert_error(client.post("/api/suggest", content=b"{not json",
                              headers={"content-type": "application/json"}), 422)
    _assert_error(client.post("/api/suggest", content=b"hello", headers={"content-type": "text/plain"}),
                  400, "content-type")


def test_bad_uploads(client):
    def post(data, files):
        return client.post("/api/suggest", data=data, files=files)

    png = _png(np.full((64, 64), 255, np.uint8))
    _assert_error(post({"ruleset": "containers"}, {"other": ("x.png", png, "image/png")}), 400, "image")
    _assert_error(post({"k": "3"}, {"image": ("x.png", png, "image/png")}), 400, "ruleset")
    _assert_error(post({"ruleset": "containers", "k": "-2"}, {"image": ("x.png", png, "image/png")}), 400, "k")
    _assert_error(post({"ruleset": "containers"}, {"image": ("x.png", b"not an image", "image/png")}), 400, "image")
    _assert_error(post({"ruleset": "containers"}, {"image": ("x.png", b"", "image/png")}), 400, "image")
    gif = io.BytesIO()
    Image.new("L", (8, 8), 255).save(gif, format="GIF")
    _assert_error(post({"ruleset": "containers"}, {"image": ("x.gif", gif.getvalue(), "image/gif")}), 400, "image")
    wide = _png(np.full((4, 5000), 255, np.uint8))
    body = _assert_error(post({"ruleset": "containers"}, {"image": ("w.png", wide, "image/png")}), 400, "image")
    assert "5000x4" in body["error"]
    truncated = _png(np.random.default_rng(0).integers(0, 255, (64, 64), dtype=np.uint8))[:300]
    _assert_error(post({"ruleset": "containers"}, {"image": ("t.png", truncated, "image/png")}), 400, "image")
    # a blank page has no strokes: the library's InputError becomes a 400
    _assert_error(post({"ruleset": "containers"}, {"image": ("b.png", png, "image/png")}), 400)


def test_upload_over_the_size_limit_is_413(client):
    noise = np.random.default_rng(1).integers(0, 255, (1000, 1000, 3), dtype=np.uint8)
    data = _png(noise)
    assert len(data) > 2 * 1024 * 1024
    _assert_error(client.post("/api/suggest", data={"ruleset": "containers"},
                              files={"image": ("big.png", data, "image/png")}), 413, "body")


def test_streamed_body_over_the_limit_is_413(untrained_suggesters):
    from fastapi.testclient import TestClient

    from shapefam.web.app import create_app
    from shapefam.web.settings import WebSettings

    app = create_app(untrained_suggesters, settings=WebSettings(max_upload_bytes=1000))

    def chunks():  # no Content-Length: the limit is enforced while reading
        for _ in range(10):
            yield b" " * 200

    with TestClient(app) as c:
        res = c.post("/api/suggest", content=chunks(), headers={"content-type": "application/json"})
    _assert_error(res, 413, "body")


BAD_BUILDS = [
    (lambda p: {"ruleset": "nope", "params": p}, 400, "ruleset"),
    (lambda p: {"ruleset": "containers", "params": {k: v for k, v in p.items() if k != "height"}}, 400, "height"),
    (lambda p: {"ruleset": "containers", "params": {**p, "height": 1e9}}, 400, "height"),
    (lambda p: {"ruleset": "containers", "params": {**p, "height": "tall"}}, 400, "height"),
    (lambda p: {"ruleset": "containers", "params": {**p, "height": True}}, 422, "params.height"),
    (lambda p: {"ruleset": "containers", "params": {**p, "height": None}}, 422, "params.height"),
    (lambda p: {"ruleset": "containers", "params": p, "seed": "1"}, 422, "seed"),
    (lambda p: {"ruleset": "containers", "params": {**p, "colour": 1.0}}, 400, "colour"),
    (lambda p: {"ruleset": "containers", "params": {**p, "type": "teapot"}}, 400, "type"),
    (lambda p: {"ruleset": "containers", "params": p, "format": "fbx"}, 422, "format"),
    (lambda p: {"ruleset": "containers", "params": p, "seed": -1}, 422, "seed"),
    (lambda p: {"ruleset": "containers"}, 422, "params"),
]


@pytest.mark.parametrize("make,status,field", BAD_BUILDS)
def test_bad_build_requests(client, make, status, field):
    params = get_ruleset("containers").space.default()
    assert "height" in params
    _assert_error(client.post("/api/build", json=make(params)), status, field)


def test_unknown_meshes_are_404(client):
    _assert_error(client.get("/api/meshes/" + "0" * 20 + ".glb"), 404, "name")
    _assert_error(client.get("/api/meshes/../../etc/passwd"), 404)
    _assert_error(client.get("/api/meshes/abc.glb"), 404, "name")
    _assert_error(client.get("/api/nothing-here"), 404)


def test_ruleset_without_a_model(untrained_suggesters):
    from fastapi.testclient import TestClient

    from shapefam.web.app import create_app

    app = create_app({"containers": untrained_suggesters["containers"]}, rulesets=["containers", "trees"])
    with TestClient(app) as c:
        listed = {r["name"]: r["has_model"] for r in c.get("/api/rulesets").json()}
        assert listed == {"containers": True, "trees": False}
        body = _assert_error(c.post("/api/suggest", json=_strokes_body(ruleset="trees")), 400, "ruleset")
        assert "containers" in body["error"]
        params = get_ruleset("trees").space.default()
        assert c.post("/api/build", json={"ruleset": "trees", "params": params}).status_code == 200


def test_point_limit(untrained_suggesters):
    from fastapi.testclient import TestClient

    from shapefam.web.app import create_app
    from shapefam.web.settings import WebSettings

    app = create_app(untrained_suggesters, settings=WebSettings(max_points=5, max_strokes=1))
    with TestClient(app) as c:
        _assert_error(c.post("/api/suggest", json=_strokes_body()), 400, "strokes")
        _assert_error(c.post("/api/suggest", json=_strokes_body(strokes=[STROKES[0]])), 400, "strokes")


class _Slow:
    """Delays a real suggester: the request time-out must answer 504."""

    def __init__(self, inner, delay):
        self.inner, self.delay, self.ruleset = inner, delay, inner.ruleset

    def suggest_strokes(self, *args, **kwargs):
        time.sleep(self.delay)
        return self.inner.suggest_strokes(*args, **kwargs)


def test_timeout_is_504(untrained_suggesters):
    from fastapi.testclient import TestClient

    from shapefam.web.app import create_app
    from shapefam.web.settings import WebSettings

    slow = _Slow(untrained_suggesters["containers"], 1.0)
    app = create_app({"containers": slow}, rulesets=["containers"], settings=WebSettings(request_timeout_s=0.1))
    with TestClient(app) as c:
        body = _assert_error(c.post("/api/suggest", json=_strokes_body()), 504)
        assert "0.1 s" in body["error"]


# ----------------------------------------------------------------------------- schema, page
def test_openapi_schema(client):
    schema = client.get("/openapi.json").json()
    paths = schema["paths"]
    for p in ("/api/rulesets", "/api/rulesets/{name}", "/api/suggest", "/api/build", "/api/meshes/{name}"):
        assert p in paths
    content = paths["/api/suggest"]["post"]["requestBody"]["content"]
    assert set(content) == {"application/json", "multipart/form-data"}
    strokes = content["application/json"]["schema"]
    assert strokes["title"] == "StrokeSuggestRequest" and {"ruleset", "strokes", "canvas"} <= set(strokes["required"])
    assert "image" in content["multipart/form-data"]["schema"]["required"]
    assert "BuildRequest" in schema["components"]["schemas"]


def test_page_and_vendored_three_are_served(client):
    page = client.get("/")
    assert page.status_code == 200 and "<canvas id=\"sketch\"" in page.text
    importmap = json.loads(re.search(r'<script type="importmap">(.*?)</script>', page.text, re.S).group(1))
    three = importmap["imports"]["three"]
    addons = importmap["imports"]["three/addons/"]
    urls = [three, addons + "controls/OrbitControls.js", addons + "loaders/GLTFLoader.js",
            addons + "environments/RoomEnvironment.js", "/static/app.js", "/static/viewer.js",
            "/static/sketch.js", "/static/style.css"]
    for url in urls:
        res = client.get(url)
        assert res.status_code == 200, url
    # every relative import of the vendored modules resolves to a served file
    for url in urls[:4]:
        text = client.get(url).text
        for rel in re.findall(r"from\s+'(\.[^']+)'", text):
            target = url.rsplit("/", 1)[0] + "/" + rel
            parts = []
            for seg in target.split("/"):
                if seg == "..":
                    parts.pop()
                elif seg != ".":
                    parts.append(seg)
            assert client.get("/".join(parts)).status_code == 200, (url, rel)


def _random_json(rng, depth=0):
    kind = rng.integers(0, 7 if depth < 3 else 4)
    if kind == 0:
        return float(rng.normal() * 10 ** rng.integers(0, 8))
    if kind == 1:
        return int(rng.integers(-5, 5000))
    if kind == 2:
        return rng.choice(["", "containers", "glb", "x" * 50, "vase-solid-koch"])
    if kind == 3:
        return None if rng.random() < 0.5 else bool(rng.random() < 0.5)
    if kind in (4, 5):
        return [_random_json(rng, depth + 1) for _ in range(rng.integers(0, 4))]
    keys = ["ruleset", "strokes", "canvas", "stroke_width", "k", "params", "seed", "format", "response", "zz"]
    return {str(rng.choice(keys)): _random_json(rng, depth + 1) for _ in range(rng.integers(0, 6))}


def test_random_bodies_never_give_a_server_error(client):
    rng = np.random.default_rng(7)
    for i in range(120):
        body = _random_json(rng)
        if isinstance(body, dict) and rng.random() < 0.5:  # mostly valid with one field broken
            good = _strokes_body() if i % 2 else {"ruleset": "jewelry",
                                                  "params": get_ruleset("jewelry").space.default()}
            body = {**good, **body}
        path = "/api/suggest" if i % 2 else "/api/build"
        res = client.post(path, json=body)
        assert res.status_code < 500, (path, body, res.text)
        if res.status_code >= 400:
            assert set(res.json()) == {"error", "field"}


def test_default_app_loads_shipped_models_lazily(tmp_path, monkeypatch):
    from fastapi.testclient import TestClient

    import shapefam.sketch2pm.suggest as suggest_mod
    from shapefam.web.app import create_app
    from shapefam.web.untrained import write_untrained_checkpoint

    models = tmp_path / "models"
    write_untrained_checkpoint("containers", models / "containers" / suggest_mod.MODEL_FILE, seed=5)
    monkeypatch.setattr(suggest_mod, "MODELS_DIR", models)
    app = create_app()
    ctx = app.state.ctx
    assert {n: ctx.has_model(n) for n in ctx.rulesets} == {"containers": True, "jewelry": False, "trees": False}
    with TestClient(app) as c:
        assert "containers" not in ctx._suggesters  # nothing loaded before the first sketch
        res = c.post("/api/suggest", json=_strokes_body(k=2))
        assert res.status_code == 200 and len(res.json()["suggestions"]) == 2
        assert ctx._suggesters["containers"].model_path == models / "containers" / suggest_mod.MODEL_FILE
        _assert_error(c.post("/api/suggest", json=_strokes_body(ruleset="jewelry")), 400, "ruleset")
    preloaded = create_app(rulesets=["containers"], preload=True)
    with TestClient(preloaded):
        assert "containers" in preloaded.state.ctx._suggesters


def test_suggest_with_refine_matches_the_library(client, untrained_suggesters):
    rulesets = {r["name"]: r for r in client.get("/api/rulesets").json()}
    assert rulesets["jewelry"]["has_refiner"] is True
    assert rulesets["trees"]["has_refiner"] is False
    body = dict(_strokes_body(k=2, refine=1), ruleset="jewelry")
    res = client.post("/api/suggest", json=body)
    assert res.status_code == 200, res.text
    got = res.json()["suggestions"]
    sug = untrained_suggesters["jewelry"]
    img = rasterize_strokes([np.asarray(s, float) for s in STROKES], CANVAS, 4.0)
    direct = sug.refine(img, sug.suggest(img, k=2), 1)
    assert [g["discrete"] for g in got] == [d.discrete for d in direct]
    assert got[0]["continuous_normalized"] == pytest.approx(list(direct[0].continuous_normalized), abs=1e-5)
    up = client.post("/api/suggest", data={"ruleset": "jewelry", "k": "2", "refine": "1"},
                     files={"image": ("sketch.png", _png(img), "image/png")})
    assert up.status_code == 200, up.text
    _assert_error(client.post("/api/suggest", json=dict(body, refine=50)), 400, "refine")
    _assert_error(client.post("/api/suggest", json=dict(body, ruleset="trees")), 400, "refiner")


def test_a_large_jpeg_upload_is_read_as_the_library_reads_the_file(client, untrained_suggesters, tmp_path):
    # a photo-sized JPEG is decoded at its decoder's reduced scale, in the app as from a file
    img = rasterize_strokes([np.asarray(s, float) * 6 for s in STROKES], (CANVAS[0] * 6, CANVAS[1] * 6), 18.0)
    path = tmp_path / "photo.jpg"
    Image.fromarray(img).save(path, quality=90)
    res = client.post("/api/suggest", data={"ruleset": "jewelry", "k": "2"},
                      files={"image": ("photo.jpg", path.read_bytes(), "image/jpeg")})
    assert res.status_code == 200, res.text
    direct = untrained_suggesters["jewelry"].suggest(path, k=2)
    for g, d in zip(res.json()["suggestions"], direct):
        assert g["discrete"] == d.discrete and g["params"] == pytest.approx(d.params)
        assert g["probability"] == pytest.approx(d.probability)
