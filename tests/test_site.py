"""The course's website (rlcourse.site): built from a quick-mode run of lesson 00, opened from disk.

One module-scoped build: lesson 00's solution executed in quick mode into a temp folder (about
half a minute), lesson 01 left without an executed copy, the site built from them. The browser
test opens the lesson page as file:// in headless Chromium (skipped where none is installed).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import nbformat
import pytest
from browser_support import RequestLog, chromium_browser, require_browser, screenshot_dir

from rlcourse import site

REPO = Path(__file__).resolve().parent.parent
# Sphinx 9 and MyST-NB 1.4 talk about each other's API changes; nothing for this course to act on.
pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")]


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    folder = tmp_path_factory.mktemp("site")
    executed = folder / "executed"
    source = REPO / "solutions" / "00_tour.ipynb"
    start = time.perf_counter()
    site.execute_quick(source, executed / "00_tour_seed0.ipynb")
    executed_s = time.perf_counter() - start
    start = time.perf_counter()
    summary = site.build(folder / "site", executed_dir=executed, lessons=["00", "01"])
    print(f"\nlesson 00 executed in {executed_s:.0f} s, site built in {time.perf_counter() - start:.0f} s")
    return summary


def test_site_has_the_start_page_the_lesson_and_says_what_is_missing(built_site):
    index = built_site["index"]
    root = index.parent
    assert built_site["lessons"] == {"00_tour": "quick"}
    assert built_site["missing"] == ["01_policy_gradient_pong"]
    start = index.read_text()
    assert "deep reinforcement learning on a laptop CPU" in start  # the README's title
    assert 'href="notebooks/00_tour.html"' in start  # the lesson table links the page, relatively
    assert "results table: written by" in (REPO / "README.md").read_text()
    assert "what is measured" in start and "mean return over 10 games against the built-in player" in start  # the README's headline table
    missing = (root / "notebooks" / "01_policy_gradient_pong.html").read_text()
    assert "--execute-missing" in missing

    page = (root / "notebooks" / "00_tour.html").read_text()
    assert page.count("<video") >= 3 and "data:video/mp4;base64," in page  # mediapy's videos survived
    assert re.search(r'<img[^>]+src="\.\./_images/[^"]+\.png"', page)  # the plots
    assert "rlcourse-rerun-note" in page and "application/vnd.jupyter.widget" not in page
    assert "quick-mode" in page
    assert "Exercise 0.1 `discounted_return`: passed" in page  # the check cell's output
    # Everything local: no script, style or image from another host; MathJax comes with the site.
    for html in root.rglob("*.html"):
        text = html.read_text()
        assert not re.search(r'(src|href)="(https?:)?//[^"]*\.(js|css|woff2?|png|svg)', text), html
    assert (root / "_static" / "mathjax" / "MathJax.js").is_file()
    assert not (root / "_sources").exists()
    # issue 45: relative links outside the lessons work (research notes, CONTRIBUTING.md, LICENSE), none goes to
    # "#../...", no page shows the build machine's folder or a solution's markers
    for html in root.rglob("*.html"):
        text = html.read_text()
        assert not re.search(r'href="#[^"]*(/|\.md"|\.png"|LICENSE)', text), html  # a file link that goes nowhere
        assert str(REPO) not in text, html
        assert "# BEGIN SOLUTION" not in text and "# END SOLUTION" not in text, html
    assert (root / "results" / "00_research.html").is_file() and 'href="../results/00_research.html' in page
    assert (root / "CONTRIBUTING.html").is_file() and 'href="CONTRIBUTING.html"' in start


def test_prepare_notebook_drops_widgets_and_notes_the_rerun_viewer():
    notebook = nbformat.v4.new_notebook()
    notebook.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": {}}
    view = {"application/vnd.jupyter.widget-view+json": {"model_id": "x", "version_major": 2}}
    notebook.cells = [
        nbformat.v4.new_code_cell("rlcourse.show_rrd(path)", outputs=[
            nbformat.v4.new_output("display_data", data=dict(view, **{"text/plain": "Viewer()"}))]),
        nbformat.v4.new_code_cell("train()", outputs=[
            nbformat.v4.new_output("display_data", data=dict(view, **{"text/plain": "steps: 100%|##| 10/10"}))]),
        nbformat.v4.new_code_cell("bare()", outputs=[nbformat.v4.new_output("display_data", data=dict(view))]),
    ]
    prepared = site.prepare_notebook(notebook)
    assert "widgets" not in prepared.metadata and "widgets" in notebook.metadata  # a copy
    rerun, bar, bare = (cell.outputs for cell in prepared.cells)
    assert "Rerun 3D recording" in rerun[0]["data"]["text/html"]
    assert bar[0]["data"] == {"text/plain": "steps: 100%|##| 10/10"}
    assert bare == []


def test_links_outside_the_lessons_are_copied_or_become_text(tmp_path):
    root, src = tmp_path / "course", tmp_path / "src"
    (root / "results").mkdir(parents=True)
    (root / "solutions").mkdir()
    (root / "results" / "01_research.md").write_text("# Notes\n\n![curves](ale.png) and [the lesson](../solutions/01_pg.ipynb)"
                                                    " and [gone](nothing.md)\n")
    (root / "results" / "ale.png").write_bytes(b"png")
    (root / "LICENSE").write_text("MIT")
    (src / "notebooks").mkdir(parents=True)
    targets = site.LinkTargets(src, {"01_pg": "01_pg.ipynb"}, root=root)
    text = targets.rewrite("See [research notes](../results/01_research.md#seeds), [License](../LICENSE), "
                           "[a folder](../results), [the web](https://example.org) and [below](#below).",
                           root / "solutions", src / "notebooks")
    assert text == ("See [research notes](../results/01_research.md#seeds), [License](../LICENSE), a folder, "
                    "[the web](https://example.org) and [below](#below).")
    note = (src / "results" / "01_research.md").read_text()
    assert "![curves](ale.png)" in note and "[the lesson](../notebooks/01_pg.ipynb)" in note and " gone\n" in note
    assert (src / "results" / "ale.png").read_bytes() == b"png" and (src / "LICENSE").read_text() == "MIT"
    assert targets.pages == ["results/01_research"]


def test_pages_show_paths_relative_to_the_course_and_no_solution_markers():
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell(
        "def f(x):\n    # BEGIN SOLUTION\n    return x\n    # END SOLUTION", outputs=[
            nbformat.v4.new_output("stream", name="stdout", text=f"saved in {REPO}/runs/00/pendulum.rrd\n"),
            nbformat.v4.new_output("display_data", data={"text/plain": f"{REPO}/runs/x.mp4"})])]
    prepared = site.prepare_notebook(notebook)
    cell = prepared.cells[0]
    assert cell.source == "def f(x):\n    return x"
    assert cell.outputs[0]["text"] == "saved in runs/00/pendulum.rrd\n"
    assert cell.outputs[1]["data"]["text/plain"] == "runs/x.mp4"


@pytest.fixture
def browser_installed():
    """Skips before the site is built where there is no browser to open it."""
    return require_browser()


def test_lesson_page_opened_from_disk_in_chromium_shows_video_plot_and_math(browser_installed, built_site):
    page_path = built_site["index"].parent / "notebooks" / "00_tour.html"
    with chromium_browser() as browser:
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        requests = RequestLog(page)
        failed = []
        # A request still in flight when the test moves to the next page (MathJax probing for a font) is aborted by
        # the navigation, not missing: only other failures (a file not found) count.
        page.on("requestfailed", lambda request: failed.append(f"{request.url} ({request.failure})")
                if not request.url.startswith("about:") and "ERR_ABORTED" not in (request.failure or "") else None)
        page.goto(page_path.as_uri(), wait_until="load")

        plots = page.locator("img[src*='_images/']")
        assert plots.count() >= 2, "expected the pendulum's angle and the learning curve"
        assert plots.first.evaluate("img => img.complete && img.naturalWidth > 100"), "a plot did not load"

        video = page.locator("video").first
        video.scroll_into_view_if_needed()
        video.evaluate("v => { v.muted = true; return v.play(); }")
        facts = video.evaluate("""v => new Promise(resolve => { const first = v.currentTime;
            setTimeout(() => resolve({readyState: v.readyState, duration: v.duration, width: v.videoWidth,
                                      first, later: v.currentTime}), 700); })""")
        assert facts["readyState"] >= 2 and facts["duration"] > 0 and facts["width"] > 0, facts
        assert facts["later"] != facts["first"], f"the video does not play: {facts}"
        page.screenshot(path=str(screenshot_dir() / "site_lesson00_video.png"))

        # MathJax (from the site's own _static/) typesets the equations.
        page.wait_for_function("() => document.querySelectorAll('.MathJax, .MathJax_Display').length > 0",
                               timeout=20000)
        page.locator(".rlcourse-rerun-note").scroll_into_view_if_needed()
        page.screenshot(path=str(screenshot_dir() / "site_lesson00_rerun_note.png"))

        page.goto(built_site["index"].as_uri(), wait_until="load")
        page.locator("a[href='notebooks/00_tour.html']").first.click()
        page.wait_for_url("**/notebooks/00_tour.html")

        assert not failed, f"requests that failed: {failed}"
        foreign = [url for url in requests.urls if not url.startswith(("file://", "data:", "blob:", "about:"))]
        assert not foreign, f"the site asked other hosts: {foreign[:10]}"
