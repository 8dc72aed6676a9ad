"""End-to-end: the viewer page in headless Debian chromium (Selenium + chromium-driver, no downloads).

Clicking a source pixel must put the target marker where ``model.match()`` puts that point, both
on the served page (answers from the server) and on the ``--static`` page (answers computed in
JavaScript). A screenshot is saved; to refresh the README's, run::

    DODUO_VIEWER_SCREENSHOT=docs/images/viewer.png DODUO_VIEWER_MODEL=dinov2-softargmax \\
        DODUO_VIEWER_PAIR=motorcycle pytest tests/test_viewer_browser.py -k served
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import doduo
from doduo.viewer import build_session, make_server, serve_in_thread, write_static
from fakes import tiny_model
from test_viewer_support import image_pair

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--hide-scrollbars", "--force-device-scale-factor=1")

MARKER_XY = "const m = document.getElementById(arguments[0]); return [+m.dataset.x, +m.dataset.y];"


def _pair():
    if os.environ.get("DODUO_VIEWER_PAIR") == "motorcycle":  # Middlebury stereo, half size
        from skimage import data

        left, right, _ = data.stereo_motorcycle()
        size = (left.shape[1] // 2, left.shape[0] // 2)
        return tuple(np.asarray(Image.fromarray(a).resize(size, Image.LANCZOS)) for a in (left, right))
    return image_pair()


@pytest.fixture(scope="module")
def case():
    name = os.environ.get("DODUO_VIEWER_MODEL")
    model = doduo.load(name) if name else tiny_model()
    pair = _pair()
    return model, pair, build_session(model, *pair, names=("source.png", "target.png"))


@pytest.fixture(scope="module")
def driver():
    if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        pytest.skip(f"needs Debian chromium and chromium-driver ({CHROMIUM}, {CHROMEDRIVER})")
    webdriver = pytest.importorskip("selenium.webdriver", reason="needs selenium (pip install -e .[test])")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    profile = tempfile.mkdtemp(prefix="doduo-chromium-")
    for f in (*FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(f)
    d = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    d.set_window_size(1400, 900)
    yield d
    d.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _wait_ready(driver):
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, 30).until(lambda d: d.execute_script("return !!(window.doduoViewer && window.doduoViewer.ready)"))


def _click_source(driver, x: float, y: float, size: tuple[int, int]) -> None:
    """Click the source stage at image pixel (x, y) (Selenium offsets are from the element centre)."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    stage = driver.find_element(By.ID, "src-stage")
    r = stage.rect
    h, w = size
    dx = (x + 0.5) / w * r["width"] - r["width"] / 2
    dy = (y + 0.5) / h * r["height"] - r["height"] / 2
    ActionChains(driver).move_to_element_with_offset(stage, round(dx), round(dy)).click().perform()


def _marker_in_image(driver, marker_id: str, stage_id: str, size: tuple[int, int]) -> np.ndarray:
    """Where a marker is drawn, in image pixels of its stage (from its on-screen box)."""
    cx, cy, left, top, width, height = driver.execute_script(
        "const m = document.getElementById(arguments[0]).getBoundingClientRect();"
        "const s = document.getElementById(arguments[1]).getBoundingClientRect();"
        "return [m.left + m.width / 2, m.top + m.height / 2, s.left, s.top, s.width, s.height];", marker_id, stage_id)
    h, w = size
    return np.array([(cx - left) / width * w - 0.5, (cy - top) / height * h - 0.5])


def _check_clicks(driver, case, clicks) -> list[float]:
    from selenium.webdriver.support.ui import WebDriverWait

    model, pair, session = case
    size = session.inspection.size
    for i, (x, y) in enumerate(clicks):
        _click_source(driver, x, y, size)
        WebDriverWait(driver, 10).until(lambda d, i=i: d.execute_script(f"return !!document.getElementById('target-marker-{i}')"))
        src = driver.execute_script(MARKER_XY, f"source-marker-{i}")
        assert abs(src[0] - x) <= 1.0 and abs(src[1] - y) <= 1.0, (src, (x, y))  # the click landed where aimed
        ref = model.match(*pair, np.array([src], np.float32))
        tgt = driver.execute_script(MARKER_XY, f"target-marker-{i}")
        np.testing.assert_allclose(tgt, ref.points[0].numpy(), atol=1e-3)  # the page's answer = match()
        drawn = _marker_in_image(driver, f"target-marker-{i}", "dst-stage", size)
        np.testing.assert_allclose(drawn, ref.points[0].numpy(), atol=1.0)  # and it is drawn there
    exported = driver.execute_script("return window.doduoViewer.exportData();")
    assert len(exported["points"]) == len(clicks)
    pts = np.array([p["source"] for p in exported["points"]], np.float32)
    ref = model.match(*pair, pts)
    np.testing.assert_allclose([p["target"] for p in exported["points"]], ref.points.numpy(), atol=1e-3)
    dense = model.match_from(model.predict(*pair), pts)  # the confidence of the cached dense pass at each pixel
    np.testing.assert_allclose([p["confidence"] for p in exported["points"]], dense.confidence.numpy(), atol=1e-4)
    colors = driver.execute_script("return window.doduoViewer.state.points.map(p => p.color);")
    assert len(set(colors)) == len(clicks)
    if session.inspection.candidates is not None:  # candidate set / heatmap drawn on the target
        painted = driver.execute_script(
            "const c = document.getElementById('dst-canvas');"
            "const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
            "let n = 0; for (let i = 3; i < d.length; i += 4) n += d[i] > 0; return n / (d.length / 4);")
        assert 0.3 < painted <= 1.0  # the excluded area is dimmed
    return driver.execute_script("return window.doduoViewer.latencies;")


def _screenshot(driver, tmp_path) -> Path:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    ActionChains(driver).move_to_element(driver.find_element(By.TAG_NAME, "aside")).perform()  # no hover preview
    out = Path(os.environ.get("DODUO_VIEWER_SCREENSHOT") or tmp_path / "viewer.png")
    out.parent.mkdir(parents=True, exist_ok=True)
    assert driver.save_screenshot(str(out))
    height = driver.execute_script("return Math.ceil(document.querySelector('main').getBoundingClientRect().bottom);")
    with Image.open(out) as im:
        assert im.size[0] >= 1000
        shot = im.convert("RGB").crop((0, 0, im.size[0], min(im.size[1], height)))  # drop the empty bottom
    shot.save(out)
    return out


def _clicks(size):
    h, w = size
    return [(0.5 * w, 0.5 * h), (0.3 * w, 0.7 * h), (0.75 * w, 0.3 * h)]


def test_served_page_marks_the_match(driver, case, tmp_path):
    server = make_server(case[2], "127.0.0.1", 0)
    serve_in_thread(server)
    try:
        driver.get(f"http://127.0.0.1:{server.server_port}/")
        _wait_ready(driver)
        assert driver.execute_script("return window.doduoViewer.mode;") == "server"
        lat = _check_clicks(driver, case, _clicks(case[2].inspection.size))
        print(f"served page, click -> drawn: {', '.join(f'{v:.1f}' for v in lat)} ms")
        driver.find_element("css selector", 'input[name="layer"][value="flow"]').click()
        from selenium.webdriver.support.ui import WebDriverWait

        js = "const i = document.getElementById('src-layer'); return i.complete && !i.hidden ? i.naturalWidth : 0;"
        WebDriverWait(driver, 10).until(lambda d: d.execute_script(js) > 0)
        assert driver.execute_script(js) == case[2].inspection.size[1]  # the flow colour layer is shown
        _screenshot(driver, tmp_path)
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
    finally:
        server.shutdown()
        server.server_close()


def test_static_page_marks_the_match(driver, case, tmp_path):
    page = write_static(case[2], tmp_path / "pair.html")
    driver.get(page.resolve().as_uri())
    _wait_ready(driver)
    assert driver.execute_script("return window.doduoViewer.mode;") == "static"
    lat = _check_clicks(driver, case, _clicks(case[2].inspection.size)[:2] + [(-0.5 + 0.2, 0.4)])
    print(f"static page, click -> drawn: {', '.join(f'{v:.1f}' for v in lat)} ms")
