"""Lesson 00 in a browser, as a learner runs it: JupyterLab on localhost, headless Chromium, Run All.

Starts JupyterLab on 127.0.0.1 (a free port, a known token, a temp folder holding a copy of
notebooks/00_tour.ipynb, quick mode through the environment conftest.py sets), opens the copy,
runs all cells and checks what a learner would see: no cell failed, every ``<video>`` has frames
and plays, the Rerun viewer drew the recording (and draws it again after the page is saved and
reloaded), the exercise's check cell printed its verdict, the self-check showed its questions
(maths typeset) and marked the unanswered stub, and
the page asked no host but this machine for anything, except the one the Rerun viewer always asks
(``api.github.com``, for its latest release; refused here and on an offline machine, harmlessly).
A screenshot goes to ``runs/browser_tests/`` (git-ignored). Skips where Chromium is not installed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from browser_support import RequestLog, chromium_browser, free_port, image_stats, network_guard, require_browser, screenshot_dir

REPO = Path(__file__).resolve().parent.parent
LESSON = REPO / "notebooks" / "00_tour.ipynb"
TOKEN = "rlcourse-browser-test"
# The Rerun web viewer (rerun-notebook 0.41) asks GitHub for its latest release each time it
# starts, and its options offer no switch for that; the request fails offline with no effect.
ALLOWED_FOREIGN_HOSTS = {"api.github.com"}


def _course_script():
    """scripts/course.py, whose lab_options() are what `make lab` starts JupyterLab with."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("course_script", REPO / "scripts" / "course.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def jupyterlab(tmp_path):
    """JupyterLab serving a temp folder with a copy of lesson 00; yields (base URL, folder)."""
    require_browser()  # skip before starting anything
    root = tmp_path / "lab"
    root.mkdir()
    shutil.copy(LESSON, root / LESSON.name)
    # No "notified about Jupyter news?" prompt and no update check (the server would ask PyPI).
    settings = tmp_path / "settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(
        json.dumps({"fetchNews": "false", "checkForUpdates": False}))
    port = free_port()
    guard_env, network_log = network_guard(tmp_path / "network_guard")  # what the server and kernels ask off the machine
    env = dict(os.environ, RLCOURSE_QUICK="1", JUPYTER_RUNTIME_DIR=str(tmp_path / "runtime"),
               JUPYTERLAB_SETTINGS_DIR=str(tmp_path / "settings"),
               JUPYTERLAB_WORKSPACES_DIR=str(tmp_path / "workspaces"), **guard_env)
    # make lab's options: no update check, no news, notes for the widgets of a kernel that is gone
    command = [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
               "--port-retries=0", f"--IdentityProvider.token={TOKEN}", f"--ServerApp.root_dir={root}",
               "--LabApp.expose_app_in_browser=True", *_course_script().lab_options()]
    if getattr(os, "geteuid", lambda: 1)() == 0:  # root (CI, containers) must say so
        command.append("--allow-root")
    log = open(tmp_path / "jupyterlab.log", "w")
    server = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=root)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"{base}/api/status?token={TOKEN}", timeout=2) as answer:
                    json.load(answer)
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    log.flush()
                    pytest.fail("JupyterLab did not start:\n" + (tmp_path / "jupyterlab.log").read_text()[-3000:])
                time.sleep(0.5)
        yield base, root, network_log
    finally:
        server.terminate()
        try:
            server.wait(timeout=15)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        log.close()


# JavaScript run in the page through window.jupyterapp (--LabApp.expose_app_in_browser).
NOTEBOOK_STATE = """() => {
  const panel = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  if (!panel || !panel.content || !panel.sessionContext) return null;
  const kernel = panel.sessionContext.session && panel.sessionContext.session.kernel;
  const cells = panel.content.widgets.map(cell => ({
    type: cell.model.type,
    count: cell.model.type === 'code' ? cell.model.executionCount : null,
    source: cell.model.sharedModel.getSource(),
    outputs: cell.model.type === 'code' ? cell.model.outputs.toJSON() : [],
  }));
  return {kernel: kernel ? kernel.status : null, cells};
}"""


def _wait_for(page, predicate, timeout_s: float, what: str, poll_s: float = 1.0):
    deadline = time.monotonic() + timeout_s
    while True:
        state = page.evaluate(NOTEBOOK_STATE)
        if state is not None and predicate(state):
            return state
        if time.monotonic() > deadline:
            summary = None if state is None else {"kernel": state["kernel"],
                                                  "counts": [c["count"] for c in state["cells"] if c["type"] == "code"]}
            pytest.fail(f"timed out after {timeout_s:.0f} s waiting for {what}; notebook state: {summary}")
        time.sleep(poll_s)


def _output_text(output: dict) -> str:
    if output.get("output_type") == "stream":
        return "".join(output.get("text", ""))
    data = output.get("data", {})
    return "".join(data.get("text/plain", ""))


def _viewer_drawn(page, screenshot_name: str, timeout_s: float = 60) -> tuple[bool, dict]:
    """Wait until the page's first Rerun viewer shows the pendulum; (drawn?, pixel facts), screenshot saved."""
    canvas = page.locator(".jp-OutputArea-output canvas").first
    canvas.wait_for(timeout=timeout_s * 1000)
    canvas.scroll_into_view_if_needed()
    deadline = time.monotonic() + timeout_s
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    while True:
        try:
            shot = canvas.screenshot(timeout=10_000)
        except PlaywrightTimeout:  # the page still moves (a reloaded page's widgets being drawn): look again
            if time.monotonic() > deadline:
                raise
            canvas.scroll_into_view_if_needed()
            time.sleep(2)
            continue
        stats = image_stats(shot)
        # Drawn: not one flat colour, and the pendulum's red bob (rgba 0.9 0.3 0.2) is in the 3D
        # view, which an empty viewer (no recording, or still loading) never shows.
        drawn = stats["std"] > 20 and stats["colours"] > 200 and stats["red_pixels"] >= 80
        if drawn or time.monotonic() > deadline:
            break
        time.sleep(2)
    (screenshot_dir() / screenshot_name).write_bytes(shot)
    return drawn, stats


def test_lesson_00_runs_in_jupyterlab_in_chromium(jupyterlab):
    base, root, network_log = jupyterlab
    started = time.monotonic()
    with chromium_browser() as browser:
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        requests = RequestLog(page)
        # Refuse the viewer's release check at once instead of waiting on a network that has none.
        page.route("https://api.github.com/**", lambda route: route.abort())
        console_errors = []
        page.on("pageerror", lambda error: console_errors.append(str(error)))
        page.goto(f"{base}/lab/tree/{LESSON.name}?token={TOKEN}", wait_until="domcontentloaded")

        _wait_for(page, lambda s: s["kernel"] == "idle" and s["cells"], 90, "the notebook to open with an idle kernel")
        page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
        # A code cell's count is null until it runs; Run All has finished when every cell has one
        # and the kernel is idle again.
        state = _wait_for(page, lambda s: s["kernel"] == "idle"
                          and all(c["count"] for c in s["cells"] if c["type"] == "code"),
                          240, "every code cell to run")
        ran_s = time.monotonic() - started

        # 1. No cell failed.
        errors = [(i, o.get("ename"), o.get("evalue")) for i, cell in enumerate(state["cells"])
                  for o in cell["outputs"] if o.get("output_type") == "error"]
        assert not errors, f"cells with errors (cell index, exception, message): {errors}"

        # 2. The check cell printed its verdict; in the learner's notebook the exercise is the stub.
        check_cells = [c for c in state["cells"] if "rlcourse.check(discounted_return" in c["source"]]
        assert len(check_cells) == 1
        check_text = "".join(_output_text(o) for o in check_cells[0]["outputs"])
        assert "Exercise 0.1 `discounted_return`: not done yet" in check_text, check_text
        assert page.get_by_text("Exercise 0.1 `discounted_return`: not done yet", exact=False).count() >= 1

        # 2b. The self-check shows its questions and marks the (unanswered) stub as Markdown, maths typeset.
        grade_cells = [c for c in state["cells"] if "lesson_00.QUIZ.grade(my_answers)" in c["source"]]
        assert len(grade_cells) == 1
        grade_markdown = "".join("".join(o.get("data", {}).get("text/markdown", "")) for o in grade_cells[0]["outputs"])
        assert "Self-check: lesson 00: 0 of 4 right" in grade_markdown and "not answered" in grade_markdown, grade_markdown
        questions = page.locator(".jp-RenderedMarkdown", has_text="What is the discounted return")
        assert questions.count() == 1
        questions.first.scroll_into_view_if_needed()
        assert questions.first.locator("mjx-container, .MathJax").count() >= 1, "the quiz's maths is not typeset"
        page.screenshot(path=str(screenshot_dir() / "lesson00_self_check.png"))

        # 2c. The self-check can be clicked: a choice's button marks it with the same grading as the dict.
        choice = page.locator(".jp-OutputArea-output button.widget-button", has_text="(a)").first
        choice.scroll_into_view_if_needed()
        choice.click()
        verdict = page.locator(".jp-OutputArea-output .jupyter-widgets .jp-RenderedMarkdown",
                               has_text=re.compile(r"(right|not yet)\."))
        verdict.first.wait_for(timeout=20_000)
        assert page.get_by_text(re.compile(r"Self-check: lesson 00: [0-9] of 4 right")).count() >= 1
        page.screenshot(path=str(screenshot_dir() / "lesson00_self_check_clicked.png"))

        # 3. Every video has frames and plays.
        videos = page.locator(".jp-OutputArea-output video")
        assert videos.count() >= 3, f"expected the pendulum clip and two rollouts, found {videos.count()} videos"
        for index in range(videos.count()):
            video = videos.nth(index)
            video.scroll_into_view_if_needed()
            video.evaluate("v => { v.muted = true; return v.play(); }")
            facts = video.evaluate("""v => new Promise(resolve => {
                const first = v.currentTime;
                setTimeout(() => resolve({readyState: v.readyState, duration: v.duration, first,
                                          later: v.currentTime, width: v.videoWidth, height: v.videoHeight,
                                          error: v.error && v.error.message}), 700);
            })""")
            assert facts["error"] is None, f"video {index}: {facts}"
            assert facts["readyState"] >= 2 and facts["duration"] > 0, f"video {index} has no frames: {facts}"
            assert facts["width"] > 0 and facts["height"] > 0, f"video {index}: {facts}"
            assert facts["later"] != facts["first"], f"video {index} does not play: {facts}"

        # 4. The Rerun viewer drew the recording: its canvas is neither blank nor an empty viewer.
        drawn, stats = _viewer_drawn(page, "lesson00_rerun_viewer.png")
        page.screenshot(path=str(screenshot_dir() / "lesson00_jupyterlab.png"))
        assert drawn, (f"the Rerun viewer's canvas looks blank or empty: {stats} "
                       f"(see {screenshot_dir() / 'lesson00_rerun_viewer.png'})")

        # 5. Reloaded with the kernel still running, the page's viewer shows the recording again
        # (the README says the inline viewer lives as long as the kernel). Saved first, as JupyterLab's
        # autosave does every two minutes: a page reloaded unsaved shows the file, which has no outputs.
        page.evaluate("() => window.jupyterapp.commands.execute('docmanager:save')")
        time.sleep(2)
        page.reload(wait_until="domcontentloaded")
        state = _wait_for(page, lambda s: s["kernel"] == "idle" and s["cells"], 90, "the reloaded notebook")
        viewer_cell = next(i for i, c in enumerate(state["cells"]) if "rlcourse.show_rrd(" in c["source"])
        page.evaluate(f"() => window.jupyterapp.shell.currentWidget.content.scrollToItem({viewer_cell}, 'center')")
        time.sleep(3)
        page.screenshot(path=str(screenshot_dir() / "lesson00_jupyterlab_reloaded.png"))
        drawn, stats = _viewer_drawn(page, "lesson00_rerun_viewer_reloaded.png")
        assert drawn, (f"after a reload the Rerun viewer is empty: {stats} "
                       f"(see {screenshot_dir() / 'lesson00_rerun_viewer_reloaded.png'})")

        # 6. Coming back the next day: saved, the kernel restarted, the page reloaded. Progress bars left their
        # text line, the viewer a note with its recording's path and how to see it again, the quiz's buttons a
        # note; no "Error displaying widget: model not found".
        page.evaluate("() => window.jupyterapp.commands.execute('docmanager:save')")
        time.sleep(2)
        page.evaluate("() => window.jupyterapp.shell.currentWidget.sessionContext.session.kernel.restart()")
        _wait_for(page, lambda s: s["kernel"] == "idle", 90, "the restarted kernel")
        page.reload(wait_until="domcontentloaded")
        state = _wait_for(page, lambda s: s["kernel"] == "idle" and s["cells"], 90, "the notebook, reopened")
        time.sleep(5)  # the widget manager has looked for the widgets' models by now
        assert page.get_by_text("Error displaying widget", exact=False).count() == 0, "a widget without its kernel"
        outputs = [o for c in state["cells"] for o in c["outputs"]]
        widgets = [o for o in outputs if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
        assert not widgets, f"widget outputs left in the reopened notebook: {widgets[:2]}"
        bars = page.locator(".rlcourse-progress", has_text="random search")
        assert bars.count() >= 1, "no progress bar's text line"
        bars.first.scroll_into_view_if_needed()  # the notebook draws only the cells in view
        assert "100%" in bars.first.text_content(), bars.first.text_content()
        note = page.locator(".rlcourse-rerun-note").first
        note.scroll_into_view_if_needed()
        words = note.text_content()
        assert "rerun runs/" in words and "run this cell," in words and str(REPO) not in words, words
        page.screenshot(path=str(screenshot_dir() / "lesson00_reopened_rerun_note.png"))
        bars.first.scroll_into_view_if_needed()
        page.screenshot(path=str(screenshot_dir() / "lesson00_reopened_progress_bars.png"))

        # 7. Nothing but this machine was asked for anything (beyond the documented host): not by the page,
        # and not by the server or its kernels (no update check against the package index, no news feed).
        foreign = requests.foreign(ALLOWED_FOREIGN_HOSTS)
        assert not foreign, f"the page made requests to other hosts: {foreign[:10]}"
        asked = network_log.read_text().splitlines() if network_log.exists() else []
        assert not asked, f"the server or a kernel asked other machines: {asked[:10]}"
        assert page.get_by_text("A newer version", exact=False).count() == 0
        hosts = sorted({urlsplit(url).netloc for url in requests.urls})
        print(f"\nrun all took {ran_s:.0f} s; {len(requests.urls)} requests to {hosts}; "
              f"viewer canvas {stats}; page errors: {console_errors[:5]}")
