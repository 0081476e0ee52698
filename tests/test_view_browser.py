"""The view page in a real browser: headless Chromium (Debian's ``chromium`` package, driven
through Playwright's Python package with that executable; Playwright's own browsers are not
used). The page renders without console errors, its 3-D canvas holds a WebGL drawing (not
the 'WebGL is not supported' notice) with the runs' colours in it, and moving the slider
changes the scene.

Chromium's WebGL runs on SwiftShader (software) here: ``--use-angle=swiftshader
--enable-unsafe-swiftshader``. Skipped when no chromium is installed, except on CI
(``CI`` set), where ``.ci/run`` installs it and a missing browser fails."""

from __future__ import annotations

import io
import os
import shutil

import numpy as np
import pytest

from studies.plots.viewer import write_view

CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]


def _chromium() -> str:
    path = os.environ.get("SQUADLIFT_CHROMIUM") or shutil.which("chromium") \
        or shutil.which("chromium-browser")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("no chromium on CI: .ci/run installs the Debian package `chromium`")
        pytest.skip("no chromium (apt-get install chromium)")
    return path


@pytest.fixture(scope="module")
def browser_page(cut_runs, tmp_path_factory):
    sync_api = pytest.importorskip("playwright.sync_api")
    executable = _chromium()
    page_path = write_view(cut_runs, tmp_path_factory.mktemp("view") / "view.html")
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_api.sync_playwright() as play:
        context = play.chromium.launch_persistent_context(
            str(profile), executable_path=executable, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1100, "height": 1150})
        try:
            page = context.new_page()
            messages: list[tuple[str, str]] = []
            page.on("console", lambda m: messages.append((m.type, m.text)))
            page.on("pageerror", lambda e: messages.append(("pageerror", str(e))))
            page.goto(page_path.as_uri())
            page.wait_for_function("document.body.dataset.ready === '1'", timeout=90_000)
            yield page, messages
        finally:
            context.close()


def _scene_pixels(page) -> np.ndarray:
    """The 3-D scene as WebGL drew it: everything in the scene's box but its canvases (the
    legend, the colour bar, and plotly's 'WebGL is not supported' notice, blue text that
    would pass for a drawing) is hidden while the screenshot is taken."""
    from PIL import Image

    page.evaluate("""() => { document.getElementById('view-scene').style.visibility = 'hidden';
        document.querySelectorAll('#view-scene canvas')
            .forEach(c => c.style.visibility = 'visible'); }""")
    try:
        shot = page.screenshot(clip=page.locator("#view-scene").bounding_box())
    finally:
        page.evaluate("""() => { document.getElementById('view-scene').style.visibility = '';
            document.querySelectorAll('#view-scene canvas')
                .forEach(c => c.style.visibility = ''); }""")
    return np.asarray(Image.open(io.BytesIO(shot)).convert("RGB")).astype(int)


def _coloured(pixels: np.ndarray) -> int:
    """Pixels with a clear hue (not white, grey or black): ropes, paths, quad-rotors."""
    return int(np.count_nonzero(pixels.max(axis=2) - pixels.min(axis=2) > 60))


pytestmark = pytest.mark.browser


def test_the_page_renders_without_console_errors(browser_page):
    page, messages = browser_page
    errors = [m for m in messages if m[0] in ("error", "pageerror")]
    assert errors == []
    assert page.evaluate("window.squadliftView.frames") > 50


def test_the_3d_canvas_holds_a_webgl_drawing(browser_page):
    page, _ = browser_page
    assert "webgl is not supported" not in page.inner_text("body").lower()
    contexts = page.evaluate("""() => Array.from(document.querySelectorAll('#view-scene canvas'))
        .filter(c => c.getContext('webgl2') || c.getContext('webgl')).length""")
    assert contexts >= 1
    pixels = _scene_pixels(page)
    assert _coloured(pixels) > 300, "the 3-D scene has (almost) nothing coloured in it"


def test_moving_the_slider_changes_the_scene(browser_page):
    page, _ = browser_page
    before = _scene_pixels(page)
    clock = page.inner_text("#clock")
    last = page.evaluate("window.squadliftView.frames") - 1
    page.locator("#slider").fill(str(last))
    page.wait_for_function(f"document.body.dataset.frame === '{last}'", timeout=30_000)
    after = _scene_pixels(page)
    assert page.inner_text("#clock") != clock and "rope 1 cut" in page.inner_text("#clock")
    changed = np.count_nonzero(np.abs(after - before).max(axis=2) > 40)
    assert changed > 200, f"only {changed} pixels of the scene changed"
