"""End to end in a real headless Chromium (Selenium driving /usr/bin/chromium): draw strokes with
mouse, pen and touch, wait for live suggestions, check that the 3D viewers draw, move a slider,
download a GLB and load it with trimesh. Screenshots go to the test artifacts folder.

Uses the shipped sketch models where they exist, else untrained networks (same code paths).
Needs Debian's ``chromium`` and ``chromium-driver`` packages and the ``selenium`` package.
"""
from __future__ import annotations

import contextlib

import io
import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
selenium = pytest.importorskip("selenium", reason="selenium is not installed (pip install selenium)")
pytestmark = pytest.mark.skipif(
    not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
    reason="needs /usr/bin/chromium and /usr/bin/chromedriver (apt-get install chromium chromium-driver)")

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.actions import interaction  # noqa: E402
from selenium.webdriver.common.actions.action_builder import ActionBuilder  # noqa: E402
from selenium.webdriver.common.actions.pointer_input import PointerInput  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

from shapefam.procedural import get_ruleset  # noqa: E402
from shapefam.sketch2pm.suggest import rasterize_strokes  # noqa: E402

CLEAR_RGB = np.array([238, 241, 246])  # the viewers' clear colour (viewer.js)
# A vase outline (mouse), its rim (pen) and a foot line (touch), as fractions of the canvas.
OUTLINE = [(0.30, 0.15), (0.26, 0.35), (0.22, 0.55), (0.30, 0.78), (0.50, 0.86), (0.70, 0.78),
           (0.78, 0.55), (0.74, 0.35), (0.70, 0.15)]
RIM = [(0.30, 0.15), (0.50, 0.12), (0.70, 0.15)]
FOOT = [(0.38, 0.90), (0.62, 0.90)]


def _wait(fn, timeout=30.0, what="condition"):
    deadline = time.monotonic() + timeout
    while True:
        value = fn()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def _suggesters(tmp_path):
    from shapefam.sketch2pm.suggest import Suggester, shipped_models
    from shapefam.web.untrained import untrained_suggester

    shipped = shipped_models()
    out, kinds = {}, {}
    for i, name in enumerate(("containers", "jewelry", "trees")):
        if name in shipped:
            out[name], kinds[name] = Suggester.load(name), "shipped"
        else:
            out[name], kinds[name] = untrained_suggester(name, tmp_path, seed=i), "untrained"
    return out, kinds


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    profile = tmp_path_factory.mktemp("chromium-profile")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-dev-shm-usage", f"--user-data-dir={profile}",
                # WebGL without a GPU: ANGLE on SwiftShader
                "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                "--window-size=1440,1200", "--force-device-scale-factor=1"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    driver.set_page_load_timeout(30)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()


def _draw(driver, canvas, points, kind):
    """One stroke through ``points`` (canvas fractions) with a mouse, pen or touch pointer."""
    rect = driver.execute_script("const r = arguments[0].getBoundingClientRect(); return [r.left, r.top, r.width, r.height];",
                                 canvas)
    left, top, w, h = rect
    xy = [(int(left + x * w), int(top + y * h)) for x, y in points]
    builder = ActionBuilder(driver, mouse=PointerInput(kind, f"{kind}-1"), duration=15)
    ptr = builder.pointer_action
    ptr.move_to_location(*xy[0])
    ptr.pointer_down()
    for (xa, ya), (xb, yb) in zip(xy, xy[1:]):  # intermediate points, so moves look like drawing
        for t in (0.5, 1.0):
            ptr.move_to_location(int(xa + t * (xb - xa)), int(ya + t * (yb - ya)))
    ptr.pointer_up()
    builder.perform()


def _viewer_ink(png: bytes) -> float:
    """Fraction of a viewer screenshot's pixels that differ clearly from the clear colour."""
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return float((np.abs(rgb - CLEAR_RGB).sum(axis=2) > 40).mean())


def test_draw_suggest_view_refine_download(browser, tmp_path, artifacts):
    from shapefam.web.app import create_app
    from shapefam.web.server import BackgroundServer

    suggesters, kinds = _suggesters(tmp_path)
    downloads = tmp_path / "downloads"
    downloads.mkdir()
    browser.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow", "downloadPath": str(downloads)})
    state = lambda expr: browser.execute_script(f"return window.shapefam && ({expr});")  # noqa: E731

    from shapefam.web.settings import WebSettings

    # a fit draws 3 x 30 shapes: on a busy CI machine that may take longer than the default limit
    with BackgroundServer(create_app(suggesters, settings=WebSettings(request_timeout_s=180))) as srv:
        browser.get(srv.url + "/")
        _wait(lambda: state("window.shapefam.state.detail !== null"), what="the rule sets to load")
        assert browser.find_element(By.ID, "ruleset").get_attribute("value") == "containers"
        canvas = browser.find_element(By.ID, "sketch")

        # ---- draw with three kinds of pointer; undo / redo the last stroke
        _draw(browser, canvas, OUTLINE, interaction.POINTER_MOUSE)
        _draw(browser, canvas, RIM, interaction.POINTER_PEN)
        _draw(browser, canvas, FOOT, interaction.POINTER_TOUCH)
        assert state("window.shapefam.sketch.strokes.map((s) => s.pointerType)") == ["mouse", "pen", "touch"]
        browser.find_element(By.ID, "undo").click()
        assert state("window.shapefam.sketch.strokes.length") == 2
        browser.find_element(By.ID, "redo").click()
        assert state("window.shapefam.sketch.strokes.length") == 3

        # ---- live suggestions arrive and every viewer draws its mesh
        _wait(lambda: state("window.shapefam.state.suggestions.length") == 3, what="suggestions")
        _wait(lambda: len(browser.find_elements(By.CSS_SELECTOR, ".card .viewer.has-mesh")) == 3
              and state("document.querySelector('#viewer-main').classList.contains('has-mesh')"),
              what="the viewers to load their meshes")
        suggestions = state("window.shapefam.state.suggestions")
        assert [s["rank"] for s in suggestions] == [1, 2, 3]
        # the page sent the strokes, so the server's answer equals the library on the same strokes
        sent = state("window.shapefam.sketch.strokes.map((s) => s.points)")
        size = state("window.shapefam.sketch.size")
        direct = suggesters["containers"].suggest_strokes([np.asarray(s, float) for s in sent], tuple(size),
                                                          stroke_width=4.0, k=3)
        assert [s["discrete"] for s in suggestions] == [d.discrete for d in direct]

        main = browser.find_element(By.ID, "viewer-main")
        viewer_png = main.screenshot_as_png
        (artifacts / "web_e2e_viewer.png").write_bytes(viewer_png)
        browser.save_screenshot(str(artifacts / "web_e2e_suggestions.png"))
        assert _viewer_ink(viewer_png) > 0.03, "the main 3D viewer looks blank"
        for i, card in enumerate(browser.find_elements(By.CSS_SELECTOR, ".card .viewer")[:3]):
            assert _viewer_ink(card.screenshot_as_png) > 0.02, f"suggestion viewer {i + 1} looks blank"

        # ---- "Fit to my drawing": the same three suggestions, fitted and ranked by drawing distance
        before_fit = sorted(json.dumps(s["discrete"], sort_keys=True) for s in suggestions)
        browser.find_element(By.ID, "fit").click()
        _wait(lambda: "fitted" in browser.find_element(By.ID, "status").text, timeout=120,
              what="the fitted suggestions")
        fitted = state("window.shapefam.state.suggestions")
        assert sorted(json.dumps(s["discrete"], sort_keys=True) for s in fitted) == before_fit
        distances = [s["drawing_distance"] for s in fitted]
        # nearest first, except that the network's first stays unless another is clearly nearer
        assert all(d is not None for d in distances) and distances[1:] == sorted(distances[1:])
        assert "fitted" in browser.find_element(By.ID, "cards-hint").text
        _wait(lambda: len(browser.find_elements(By.CSS_SELECTOR, ".card .viewer.has-mesh")) == 3,
              what="the fitted meshes")
        browser.save_screenshot(str(artifacts / "web_e2e_fitted.png"))

        # ---- orbit the main viewer (drag) and zoom (wheel): the picture changes
        ActionChains(browser).move_to_element(main).click_and_hold().move_by_offset(80, 10).release().perform()
        ActionChains(browser).scroll_to_element(main).perform()
        browser.execute_script("arguments[0].dispatchEvent(new WheelEvent('wheel', {deltaY: -300, bubbles: true,"
                               " clientX: 10, clientY: 10}));", main.find_element(By.TAG_NAME, "canvas"))
        orbited = main.screenshot_as_png
        assert orbited != viewer_png

        # ---- move the first slider: the mesh is rebuilt with the new value
        slider = browser.find_element(By.CSS_SELECTOR, "#sliders input[type=range]")
        name = slider.get_attribute("data-param")
        before = state(f"window.shapefam.state.params[{json.dumps(name)}]")
        builds = state("window.shapefam.state.buildCount")
        # click far from the preset value (Selenium offsets count from the element's centre)
        spec = get_ruleset("containers").space.parameter(name)
        target = 0.15 if (before - spec.low) / (spec.high - spec.low) > 0.5 else 0.85
        offset = int(slider.size["width"] * (target - 0.5))
        ActionChains(browser).move_to_element_with_offset(slider, offset, 0).click().perform()
        _wait(lambda: state("window.shapefam.state.buildCount") > builds, what="the refined mesh")
        after = state(f"window.shapefam.state.params[{json.dumps(name)}]")
        assert after != pytest.approx(before)
        assert spec.low <= after <= spec.high
        browser.save_screenshot(str(artifacts / "web_e2e_refined.png"))

        # ---- download the refined shape as GLB and load it with trimesh
        params = state("window.shapefam.state.params")
        mesh_id = state("window.shapefam.state.meshId")
        browser.find_element(By.ID, "download-glb").click()
        path = _wait(lambda: next((p for p in downloads.glob("*.glb")), None), what="the GLB download")
        _wait(lambda: not list(downloads.glob("*.crdownload")), what="the download to finish")
        assert mesh_id in path.name
        scene = trimesh.load(path, file_type="glb")
        mesh = scene.to_mesh() if isinstance(scene, trimesh.Scene) else scene
        shape = get_ruleset("containers").build(params, seed=0)
        assert len(mesh.faces) == len(shape.mesh.faces)
        np.testing.assert_allclose(mesh.bounds, shape.mesh.bounds, atol=1e-4)
        shutil.copy(path, artifacts / "web_e2e_download.glb")

        # ---- clear, then upload a drawing: suggestions come from the image path
        count = state("window.shapefam.state.suggestCount")
        browser.find_element(By.ID, "clear").click()
        assert state("window.shapefam.sketch.isEmpty")
        drawing = rasterize_strokes([np.asarray(s, float) for s in sent], tuple(size), 4.0)
        png = tmp_path / "drawing.png"
        Image.fromarray(drawing).save(png)
        browser.find_element(By.ID, "upload").send_keys(str(png))
        _wait(lambda: state("window.shapefam.state.suggestCount") > count, what="suggestions for the upload")
        uploaded = state("window.shapefam.state.suggestions")
        direct = suggesters["containers"].suggest(drawing, k=3)
        assert [s["discrete"] for s in uploaded] == [d.discrete for d in direct]
        _wait(lambda: len(browser.find_elements(By.CSS_SELECTOR, ".card .viewer.has-mesh")) == 3, what="meshes")
        browser.save_screenshot(str(artifacts / "web_e2e_upload.png"))

        errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
    (artifacts / "web_e2e_models.json").write_text(json.dumps(kinds, indent=1))


@contextlib.contextmanager
def _page(browser, tmp_path, ruleset):
    """The page served with the shipped (or untrained) models, showing ``ruleset``; yields a
    function evaluating a JavaScript expression in it."""
    from shapefam.web.app import create_app
    from shapefam.web.server import BackgroundServer

    suggesters, _ = _suggesters(tmp_path)
    state = lambda expr: browser.execute_script(f"return window.shapefam && ({expr});")  # noqa: E731
    with BackgroundServer(create_app(suggesters)) as srv:
        browser.get(srv.url + "/")
        _wait(lambda: state("window.shapefam.state.detail !== null"), what="the rule sets to load")
        _choose_ruleset(browser, state, ruleset)
        yield state


def _choose_ruleset(browser, state, name):
    from selenium.webdriver.support.ui import Select

    Select(browser.find_element(By.ID, "ruleset")).select_by_value(name)
    _wait(lambda: state("window.shapefam.state.detail && window.shapefam.state.detail.name") == name,
          what=f"the {name} rule set")


def test_sliders_mark_parameters_the_sketch_cannot_show(browser, tmp_path, artifacts):
    with _page(browser, tmp_path, "jewelry") as state:
        ring = [(0.5 + 0.3 * np.cos(t), 0.5 + 0.3 * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 24)]
        _draw(browser, browser.find_element(By.ID, "sketch"), ring, interaction.POINTER_MOUSE)
        _wait(lambda: len(browser.find_elements(By.CSS_SELECTOR, "#sliders .slider")) > 0, what="sliders")
        tagged = {row.find_element(By.TAG_NAME, "input").get_attribute("data-param")
                  for row in browser.find_elements(By.CSS_SELECTOR, "#sliders .slider")
                  if row.find_elements(By.CSS_SELECTOR, ".slider-tag")}
        browser.save_screenshot(str(artifacts / "web_e2e_hidden_parameters.png"))
    assert tagged == {p.name for p in get_ruleset("jewelry").space.continuous if not p.visible}


def test_match_my_lines_refines_where_a_refiner_ships(browser, tmp_path, artifacts):
    with _page(browser, tmp_path, "jewelry") as state:
        ring = [(0.5 + 0.28 * np.cos(t), 0.55 + 0.32 * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 24)]
        _draw(browser, browser.find_element(By.ID, "sketch"), ring, interaction.POINTER_MOUSE)
        _wait(lambda: state("window.shapefam.state.suggestions.length") == 3, what="suggestions")
        before = state("window.shapefam.state.suggestions")
        button = browser.find_element(By.ID, "refine-lines")
        assert button.is_displayed() and button.is_enabled()
        button.click()
        _wait(lambda: "matched to your lines" in browser.find_element(By.ID, "status").text, timeout=60,
              what="the refined suggestions")
        after = state("window.shapefam.state.suggestions")
        # the same discrete choices in the same order; the continuous parameters moved
        assert [s["discrete"] for s in after] == [s["discrete"] for s in before]
        assert any(a["continuous_normalized"] != b["continuous_normalized"] for a, b in zip(after, before))
        assert "refiner" in browser.find_element(By.ID, "cards-hint").text
        browser.save_screenshot(str(artifacts / "web_e2e_match_lines.png"))
        # no refiner ships for trees: no button
        _choose_ruleset(browser, state, "trees")
        assert not browser.find_element(By.ID, "refine-lines").is_displayed()
