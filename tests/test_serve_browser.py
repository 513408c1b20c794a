"""``linknet serve`` end to end in a real headless browser (Playwright driving Debian's Chromium,
which ``.ci/run`` installs; skipped, with the reason, only where either is absent): upload a
bundled example, delete a joint, add it back, see the answer return to the truth, play, export
and read the exported JSON back."""

import json
import os
import shutil
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
pytest.importorskip("fastapi", reason="the web extra is not installed")
playwright = pytest.importorskip("playwright.sync_api", reason="playwright (python) is not installed")
if not Path(CHROMIUM).is_file():
    pytest.skip(f"{CHROMIUM} is absent (apt-get install chromium)", allow_module_level=True)

from linknet.candidates import read_recognition  # noqa: E402
from linknet.data.labels import read_label  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.interface.web.app import background_server, create_app  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "linknet" / "examples"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def _msg(page):
    return page.inner_text("#message")


def _idle(page):
    page.wait_for_function("() => window.linknet.state() !== null && !window.linknet.busy()", timeout=60_000)
    return page.evaluate("() => window.linknet.state()")


def test_correct_play_and_export_in_the_browser(tmp_path):
    app = create_app(load_default_model("sketch"), tmp_path / "work")
    with background_server(app) as url, playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1300, "height": 900}, accept_downloads=True)
            page.goto(url + "/")
            page.set_input_files("#file", str(EXAMPLES / "sketch.png"))
            state = _idle(page)
            assert state["min_steps"] == 0 and state["correct"] and state["steps"] == 0
            # delete a joint of the answer: the answer is wrong now
            victim = state["solutions"][0]["candidate_joints"][0]
            spot = next(j for j in state["joints"] if j["id"] == victim)
            page.click("button[data-mode=delete]")
            page.click(f"circle[data-joint='{victim}']")
            state = _idle(page)
            assert state["steps"] == 1 and not state["correct"] and victim not in [j["id"] for j in state["joints"]]
            # add it back with one click where it was: the answer is the truth again
            page.click("button[data-mode=add]")
            xy = page.evaluate("([x, y]) => window.linknet.toScreen(x, y)", [spot["x"], spot["y"]])
            page.mouse.click(xy["x"], xy["y"])
            state = _idle(page)
            assert state["steps"] == 2 and state["correct"] and state["remaining_steps"] == 0
            assert "Corrections: 2" in page.inner_text("#counter")
            # play: the mechanism moves over the image, its paths traced
            page.click("#play")
            page.wait_for_selector("#anim line", timeout=30_000)
            assert page.locator("#paths polyline").count() >= 1
            assert "crank" in page.inner_text("#motion-text")
            shot = Path(os.environ.get("LINKNET_SERVE_SCREENSHOT") or tmp_path / "serve.png")
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 10_000
            page.click("#play")  # stop
            # export the corrected mechanism: SPEC section 2, its top answer the truth
            with page.expect_download(timeout=8000) as download:
                page.click("#exports a[data-kind=json]")
            saved = tmp_path / "exported.json"
            shutil.copyfile(download.value.path(), saved)
            data, cands, solutions = read_recognition(saved)
            assert {"image", "width", "height", "candidates", "solutions"} <= set(data)
            assert [c["kind"] for c in json.loads(saved.read_text())["corrections"]] == ["delete_joint", "add_joint"]
            label = read_label(EXAMPLES / "labels" / "sketch.json")
            assert solution_correct(solutions[0].linkage, scoring_truth(label), match_radius(label.width, label.height))
            # a bad upload: a clear message in the page, the session kept
            bad = tmp_path / "notes.png"
            bad.write_bytes(b"not an image at all")
            page.set_input_files("#file", str(bad))
            page.wait_for_function("() => document.querySelector('#message').className === 'error'")
            assert "notes.png" in page.inner_text("#message")
            assert _idle(page)["id"] == state["id"]
        finally:
            browser.close()
