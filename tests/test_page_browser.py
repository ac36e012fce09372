"""The report page in a real browser: headless Chromium (Debian's ``chromium``) driven by Playwright.

Marked ``browser`` (``make test-browser``; CI installs chromium first). Skips with the reason
where Playwright or the browser is absent. ``INTERGEN_PHYS_PAGE_SCREENSHOT=PATH`` also keeps the
first screen (1280x900) of the demo's page there: the README's picture comes from this test.
"""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import CMU

from intergen_phys.cli import EXIT_GATE, EXIT_OK, main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.formats.clip import Clip

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("INTERGEN_PHYS_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
#: As the machine notes advise: no background networking (this machine's network is closed), software WebGL.
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
BACKGROUND = np.array([238, 240, 243])  # the 3D view's clear colour (#eef0f3)


def _sampled(clip: Clip, projected: bool) -> Clip:
    meta = {"source": "intergen-phys sample", "seed": 4}
    joints = clip.joints.copy()
    if projected:
        meta["projection"] = {"schedule": "end4", "strength": "kinematic", "steps": []}
        joints[1, :, :, 0] += 0.3  # the projected version stands elsewhere: the views must differ
    return Clip(joints, clip.fps, text="two people walk toward each other", meta=meta)


@pytest.fixture(scope="module")
def report_page(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("clips")
    base = example_pair(60)
    _sampled(base, False).save(folder / "a_plain.npz")
    _sampled(base, True).save(folder / "b_projected.npz")
    joints = base.joints.copy()
    joints[1, 20:40] = joints[0, 20:40] + np.array([0.0, 0.0, 0.15])  # person 2 walks into person 1
    Clip(joints, base.fps, text="overlap").save(folder / "c_overlap.npz")
    Clip(joints[:, :50], base.fps, text="overlap").save(folder / "e_overlap.npz")  # two: the gate's rise is significant
    example_pair(45).save(folder / "d_short.npz")
    standing = np.repeat(example_pair(90).joints[:, -1:], 40, axis=1)  # the example's last pose, held: clean
    Clip(standing, base.fps, text="two people stand").save(folder / "f_standing.npz")
    out = tmp_path_factory.mktemp("report")
    assert main(["audit", str(folder), "--out", str(out), "--gate", "real"]) == EXIT_GATE
    return out / "report.html"


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e "
                                   "'.[browser]', or make test-browser)")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium; INTERGEN_PHYS_CHROMIUM names another)")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield browser
        browser.close()


@pytest.fixture
def page(browser, report_page):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.problems = []
    page.on("console", lambda m: page.problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.problems.append(str(e)))
    page.goto(report_page.as_uri())
    page.wait_for_selector("body[data-ready='1']", timeout=30_000)
    yield page
    page.close()


def _pixels(page, selector: str = "#stages canvas") -> np.ndarray:
    import imageio.v3 as iio

    return iio.imread(io.BytesIO(page.locator(selector).first.screenshot()))[..., :3].astype(int)


def _middle(pixels: np.ndarray, person: int) -> np.ndarray:
    """The mean pixel position (row, column) of person 1's blue or person 2's orange."""
    r, b = pixels[..., 0], pixels[..., 2]
    mask = (b - r > 50) if person == 0 else (r - b > 60)
    return np.argwhere(mask).mean(axis=0)


def _set_frame(page, frame: int) -> None:
    page.evaluate("""(t) => { const s = document.getElementById('slider'); s.value = String(t);
                      s.dispatchEvent(new Event('input')); }""", frame)


def _rows(page) -> list[str]:
    return page.eval_on_selector_all("#table tbody tr", "rows => rows.map(r => r.dataset.clip)")


def test_opens_on_the_first_flagged_clip_in_the_first_screen_without_errors(page):
    assert page.problems == []
    flagged = page.evaluate("Object.keys(DATA.clips).filter(n => DATA.clips[n].flags.length)")
    assert flagged and page.text_content("#clip-title").startswith(flagged[0])
    box = page.locator("#stages canvas").first.bounding_box()
    assert box["y"] + box["height"] <= 900 and box["x"] + box["width"] <= 1280 and box["height"] > 200


def test_the_3d_view_draws_both_persons_and_the_slider_moves_them(page):
    page.evaluate("location.hash = 'clip=d_short'")
    page.wait_for_function("document.getElementById('clip-title').textContent.startsWith('d_short')")
    _set_frame(page, 0)
    first = _pixels(page)
    differs = np.abs(first - BACKGROUND).sum(-1) > 40
    assert differs.mean() > 0.05  # not blank: floor and bodies drawn
    blue = (first[..., 2] - first[..., 0] > 50).sum()  # person 1 (as _middle tells them apart)
    orange = (first[..., 0] - first[..., 2] > 60).sum()  # person 2
    assert blue > 150 and orange > 150, (blue, orange)
    _set_frame(page, 40)
    assert page.text_content("#frame-label").startswith("frame 40")
    later = _pixels(page)
    assert (np.abs(later - first).sum(-1) > 40).sum() > 300  # the picture changed
    # and person 1 walked: the middle of its pixels moved (about 1 m toward person 2 in 40 frames)
    assert np.linalg.norm(_middle(later, person=0) - _middle(first, person=0)) > 15
    _set_frame(page, 0)
    assert (np.abs(_pixels(page) - first).sum(-1) > 40).sum() < 50  # and frame 0 draws as before
    assert page.problems == []


def test_penetrating_frames_are_marked_and_drawn_in_red(page):
    page.evaluate("location.hash = 'clip=c_overlap'")
    page.wait_for_function("document.getElementById('clip-title').textContent.startsWith('c_overlap')")
    marks = page.eval_on_selector_all("#timeline rect.mark", "r => r.map(x => [+x.dataset.start, +x.dataset.stop])")
    assert [20, 39] in marks or any(a <= 21 and b >= 38 for a, b in marks), marks
    _set_frame(page, 30)
    red = lambda px: ((px[..., 0] > 180) & (px[..., 1] < 90) & (px[..., 2] < 80)).sum()  # noqa: E731
    assert red(_pixels(page)) > 100
    _set_frame(page, 5)  # before person 2 walks in: nothing penetrates
    assert red(_pixels(page)) < 20


def test_sorting_the_table_reorders_it_and_the_filter_keeps_flagged_clips(page):
    values = page.evaluate("Object.fromEntries(Object.entries(DATA.clips).map(([n, c]) => [n, c.values.jitter]))")
    page.click("#table thead th[data-key='jitter']")
    assert _rows(page) == sorted(values, key=lambda n: (values[n], n))
    page.click("#table thead th[data-key='jitter']")
    assert _rows(page) == sorted(values, key=lambda n: (-values[n], n))
    page.check("#only-flagged")
    flagged = page.evaluate("Object.keys(DATA.clips).filter(n => DATA.clips[n].flags.length)")
    assert sorted(_rows(page)) == sorted(flagged) and len(flagged) < len(values)


def test_a_gate_failure_links_to_its_clip(page):
    link = page.locator(".failure", has_text="penetration").locator("a.clip-link", has_text="c_overlap")
    page.evaluate("location.hash = 'clip=d_short'")
    page.wait_for_function("document.getElementById('clip-title').textContent.startsWith('d_short')")
    link.click()
    page.wait_for_function("document.getElementById('clip-title').textContent.startsWith('c_overlap')")
    assert page.get_attribute("#table tbody tr.selected", "data-clip") == "c_overlap"


def test_plain_and_projected_play_side_by_side_on_one_timeline(page):
    page.evaluate("location.hash = 'clip=b_projected'")
    page.wait_for_function("document.querySelectorAll('#stages canvas').length === 2")
    tags = page.eval_on_selector_all("#stages .tag", "t => t.map(x => x.textContent)")
    assert tags == ["plain: a_plain", "projected: b_projected"]
    _set_frame(page, 10)
    left, right = (_pixels(page, f"#stages .stage:nth-child({k}) canvas") for k in (1, 2))
    assert (np.abs(left - right).sum(-1) > 40).sum() > 100  # person 2 stands elsewhere in the projected one
    # one framing for both views: person 1, the same in both clips, is drawn in the same place and size
    assert np.linalg.norm(_middle(left, person=0) - _middle(right, person=0)) < 3
    blue = [((px[..., 2] - px[..., 0]) > 50).sum() for px in (left, right)]
    assert abs(blue[0] - blue[1]) < 0.1 * max(blue)
    page.uncheck("#side-by-side")
    page.wait_for_function("document.querySelectorAll('#stages canvas').length === 1")
    assert page.problems == []


def test_the_demo_writes_a_page_that_plays_plain_and_projected_side_by_side(browser, tmp_path, capsys):
    out = tmp_path / "demo"
    partner = [str(CMU / "pairs" / n) for n in ("18_01.bvh", "19_01.bvh")]
    with_partner = all(Path(p).exists() for p in partner)
    args = ["demo", "--out", str(out), "--no-render", *(["--partner", *partner] if with_partner else [])]
    assert main(args) == EXIT_OK
    uri = (out / "report.html").resolve().as_uri()
    assert f"the report page (open it in a browser): {uri}" in capsys.readouterr().out
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    problems = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.goto((out / "report.html").as_uri())
    page.wait_for_selector("body[data-ready='1']", timeout=30_000)
    names = page.eval_on_selector_all("#table tbody tr", "rows => rows.map(r => r.dataset.clip)")
    assert names == ["plain", "projected", "reaction"] if with_partner else ["plain", "projected"]
    page.evaluate("location.hash = 'clip=projected'")
    page.wait_for_function("document.querySelectorAll('#stages canvas').length === 2")
    _set_frame(page, 60)
    page.wait_for_timeout(100)
    shot = os.environ.get("INTERGEN_PHYS_PAGE_SCREENSHOT")
    if shot:
        page.screenshot(path=shot)
    assert problems == []
    page.close()
