"""A lesson opened again the next day (issue 45): what a notebook keeps of its widgets once their kernel is gone.

One small notebook runs in a real kernel (nbclient): a trainer's bar that its budget ends, a bar an error
stops, a Rerun viewer and a quiz with its buttons. Closed bars must have left text (and a drawn bar) in place of
their widget; the viewer and the buttons carry the note that the course's JupyterLab
(scripts/jupyter_lab_config.py) shows in their place once the kernel is gone.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import nbclient
import nbformat
import pytest

from rlcourse.saved_outputs import KEY, WIDGET_VIEW, replace_gone_widgets

REPO = Path(__file__).resolve().parent.parent

CELLS = [
    """import numpy as np, mujoco, rlcourse
from rlcourse.budgets import TrainingBudget
from rlcourse.progress import BudgetBar, progress_bar
budget = TrainingBudget(max_env_steps=1000)
budget.start_clock()
with BudgetBar(budget, "planted bug") as bar:  # updated every 300 steps: the last update is at 900
    steps = 0
    while not budget.exhausted(steps):
        steps += 100
        if steps % 300 == 0:
            bar.update(steps, ret=float("nan"), won="nan")""",
    """bar = progress_bar(10, "stopped early", unit="episode")
try:
    for episode in range(10):
        if episode == 4:
            raise KeyboardInterrupt
        bar.update(1)
except KeyboardInterrupt:
    pass
finally:
    bar.close()""",
    """model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
data = mujoco.MjData(model)
recorder = rlcourse.RerunRecorder(model, "saved outputs test")
for _ in range(3):
    mujoco.mj_step(model, data)
    recorder.add_step(data)
rlcourse.show_rrd(recorder.save(rlcourse.runs_dir("test_saved_outputs") / "ball.rrd"))""",
    """from rlcourse.self_check import lesson_00
lesson_00.QUIZ""",
]


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell(source) for source in CELLS]
    nbclient.NotebookClient(notebook, timeout=240, kernel_name="python3").execute()
    return notebook


def _widgets(cell) -> list:
    return [o for o in cell.outputs if WIDGET_VIEW in o.get("data", {})]


def test_a_bar_its_budget_ends_is_left_as_a_full_green_line_without_nan(executed):
    outputs = executed.cells[0].outputs
    assert not _widgets(executed.cells[0])
    (bar,) = [o for o in outputs if "text/html" in o.get("data", {})]
    text, drawn = bar["data"]["text/plain"], bar["data"]["text/html"]
    assert text.startswith("planted bug: 100%") and "1.00k/1.00k" in text, text
    assert "nan" not in text and "ret=-" in text and "won=-" in text, text
    assert "width:100.0%" in drawn and "#5cb85c" in drawn  # full, and tqdm's green


def test_a_bar_an_interrupt_stops_stays_where_it_stopped_in_red(executed):
    (bar,) = [o for o in executed.cells[1].outputs if "text/html" in o.get("data", {})]
    assert bar["data"]["text/plain"].startswith("stopped early:  40%")
    assert "width:40.0%" in bar["data"]["text/html"] and "#d9534f" in bar["data"]["text/html"]
    assert not _widgets(executed.cells[1])


def test_the_viewer_is_replaced_by_its_path_and_how_to_see_it_once_its_kernel_is_gone(executed):
    notebook = json.loads(nbformat.writes(executed))
    (viewer,) = _widgets(nbformat.from_dict(notebook["cells"][2]))
    pid = viewer["metadata"][KEY]["kernel_pid"]
    assert replace_gone_widgets(notebook, alive_pids={pid}) == 0  # the kernel still runs: the viewer stays
    assert replace_gone_widgets(notebook, alive_pids=set()) == 2  # the viewer and the quiz's buttons
    notes = [o["data"] for o in notebook["cells"][2]["outputs"] if o["output_type"] == "display_data"]
    note = notes[0]["text/plain"]
    assert WIDGET_VIEW not in notes[0]
    assert "runs/test_saved_outputs/ball.rrd" in note and str(REPO) not in note  # relative to the course folder
    assert "run this cell," in note and "rerun runs/test_saved_outputs/ball.rrd" in note
    printed = "".join("".join(o.get("text", "")) for o in notebook["cells"][2]["outputs"])
    assert str(REPO) not in printed


def test_the_quiz_shows_its_questions_and_buttons_with_a_note_for_later(executed):
    outputs = executed.cells[3].outputs
    assert "What is the discounted return" in "".join(outputs[0]["data"]["text/markdown"])
    (buttons,) = _widgets(executed.cells[3])
    note = buttons["metadata"][KEY]
    assert "run this cell" in note["when_gone"]["text/plain"] and note["on_site"] is False


def test_the_course_jupyterlab_uses_the_notes_on_open_and_on_save(tmp_path):
    spec = importlib.util.spec_from_file_location("lab_config", REPO / "scripts" / "jupyter_lab_config.py")
    config = importlib.util.module_from_spec(spec)
    config.get_config = lambda: _Config()
    spec.loader.exec_module(config)
    c = config.c
    assert c.LabApp.news_url is None and c.LabApp.check_for_updates_class.endswith("NeverCheckForUpdate")
    manager = c.ServerApp.contents_manager_class(root_dir=str(tmp_path))
    output = nbformat.v4.new_output("display_data", data={WIDGET_VIEW: {"model_id": "x"}, "text/plain": "Viewer()"},
                                    metadata={KEY: {"kernel_pid": -1, "when_gone": {"text/plain": "the note"}}})
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("show()", outputs=[output])])
    nbformat.write(notebook, tmp_path / "lesson.ipynb")
    import asyncio

    model = asyncio.run(manager.get("lesson.ipynb"))
    assert model["content"]["cells"][0]["outputs"][0]["data"] == {"text/plain": "the note"}
    model = {"type": "notebook", "format": "json", "content": json.loads(nbformat.writes(notebook))}
    asyncio.run(manager.save(model, "saved.ipynb"))
    saved = nbformat.read(tmp_path / "saved.ipynb", as_version=4)
    assert saved.cells[0].outputs[0]["data"] == {"text/plain": "the note"}


class _Config:
    """Enough of traitlets' config object for reading scripts/jupyter_lab_config.py."""

    def __init__(self):
        self._sections = {}

    def __getattr__(self, name):
        return self._sections.setdefault(name, type("Section", (), {})())
