"""End to end: the arm's SolaraViz page in headless Chromium, stepped with its Step button.

Needs Debian's chromium-headless-shell (or chromium) and the pip packages playwright,
solara-assets, ipyvue<2 and ipyvuetify<2. Without a browser it skips locally and fails
under CI=true. BROWSER_TEST_APP runs it against another Solara app file.
"""

from __future__ import annotations

import io
import os
import re

import pytest
from browser import chromium_page, require_chromium, solara_server

APP = os.environ.get("BROWSER_TEST_APP", "models/mjr/app.py")
STEPS = 3

# SolaraViz's own widgets (mesa 3.5: ModelController / SimulatorController, ShowSteps,
# ComponentsView's GridDraggable with one grid item per component).
STEP_BUTTON = ("button", "Step")
TIME_TEXT = re.compile(r"^\s*Time:\s*\S+")
DRAWING = ".vue-grid-layout .vue-grid-item img"  # solara.FigureMatplotlib -> <img src=blob:>

HINT = (
    "SolaraViz needs ipyvue<2 and ipyvuetify<2 (Mesa issue #3806: with 3.x the grid stays "
    "blank, 'GlobalVue.use is not a function') and the front-end assets served locally "
    "(pip install solara-assets); a 404 under /_solara/cdn/ names a missing asset."
)


def _png_difference(before: bytes, after: bytes) -> float:
    """Fraction of pixels that differ between two PNG screenshots."""
    from PIL import Image, ImageChops

    a = Image.open(io.BytesIO(before)).convert("RGB")
    b = Image.open(io.BytesIO(after)).convert("RGB")
    if a.size != b.size:
        b = b.resize(a.size)
    diff = ImageChops.difference(a, b).convert("L").point(lambda v: 255 if v > 16 else 0)
    changed = diff.histogram()[255]
    return changed / (a.size[0] * a.size[1])


def _wait_until_drawn(drawing) -> None:
    """Wait until the drawing's current image is visible and loaded."""
    from playwright.sync_api import expect

    expect(drawing).to_be_visible()
    expect(drawing).to_have_js_property("complete", True)
    expect(drawing).not_to_have_js_property("naturalWidth", 0)


@pytest.mark.browser
def test_solaraviz_step_redraws_the_arm(tmp_path):
    exe = require_chromium()  # skips (or, under CI=true, fails) before importing playwright
    from playwright.sync_api import expect

    with solara_server(APP) as server, chromium_page(exe) as (page, log):

        def report(what: str) -> str:
            return (
                f"{what}\n{HINT}\n--- browser problems ---\n"
                + "\n".join(log.problems() or ["(none)"])
                + "\n--- browser console ---\n"
                + "\n".join(log.console[-40:] or ["(none)"])
                + f"\n--- server output ---\n{server.output()[-6000:]}"
            )

        page.goto(server.url, wait_until="domcontentloaded")
        step = page.get_by_role(STEP_BUTTON[0], name=STEP_BUTTON[1], exact=True)
        time_text = page.get_by_text(TIME_TEXT).first
        drawing = page.locator(DRAWING).first
        try:
            step.wait_for(state="visible", timeout=30_000)
            time_text.wait_for(state="visible")
            _wait_until_drawn(drawing)
        except Exception as exc:
            page.screenshot(path=tmp_path / "not-rendered.png", full_page=True)
            pytest.fail(report(f"SolaraViz did not render: {exc}"), pytrace=False)

        page.screenshot(path=tmp_path / "page-before.png", full_page=True)
        before = drawing.screenshot(path=tmp_path / "arm-before.png")
        first_src = drawing.get_attribute("src")

        for _ in range(STEPS):
            shown = time_text.inner_text()
            expect(step).to_be_enabled()
            step.click()
            # re-rendered: ShowSteps shows the new model time
            expect(time_text).not_to_have_text(shown, timeout=15_000)

        # the drawing is a new image (FigureMatplotlib sends new PNG bytes)
        expect(drawing).not_to_have_attribute("src", first_src or "", timeout=15_000)
        _wait_until_drawn(drawing)
        page.wait_for_timeout(300)  # let the last frame settle
        after = drawing.screenshot(path=tmp_path / "arm-after.png")
        page.screenshot(path=tmp_path / "page-after.png", full_page=True)

        changed = _png_difference(before, after)
        assert changed > 0.002, report(
            f"the arm drawing did not change after {STEPS} steps "
            f"({changed:.4%} of pixels differ; screenshots in {tmp_path})"
        )
        assert not log.problems(), report("the page logged problems")
        assert not server.cdn_misses(), report(
            "solara's CDN proxy missed assets (served nothing from the network, but the page "
            "is incomplete):\n" + "\n".join(server.cdn_misses())
        )
