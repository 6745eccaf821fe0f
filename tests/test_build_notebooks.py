import json
from pathlib import Path

import nbformat
import pytest

from rlcourse.build_notebooks import SolutionMarkerError, stale_notebooks, strip_solutions, student_notebook
from rlcourse.paths import REPO_ROOT

SOURCE = '''def f(x):
    """Docstring stays."""
    # BEGIN SOLUTION
    y = x + 1
    return y
    # END SOLUTION

print(f)'''


def test_a_region_becomes_an_indented_stub_and_the_signature_stays():
    out = strip_solutions(SOURCE)
    assert out == ('def f(x):\n    """Docstring stays."""\n    # YOUR CODE HERE\n    raise NotImplementedError\n\nprint(f)')
    compile(out, "cell", "exec")  # the stub is valid Python


@pytest.mark.parametrize("source,message", [
    ("def f():\n    # BEGIN SOLUTION\n    pass", "has no # END SOLUTION"),
    ("def f():\n    pass\n    # END SOLUTION", "without # BEGIN SOLUTION"),
    ("def f():\n    # BEGIN SOLUTION\n    # BEGIN SOLUTION\n    # END SOLUTION", "inside a region"),
    ("# BEGIN SOLUTION\nx = 1\n# END SOLUTION", "inside a function body"),
])
def test_malformed_markers_are_clear_errors(source, message):
    with pytest.raises(SolutionMarkerError, match=message):
        strip_solutions(source)


def test_student_notebook_drops_outputs():
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(SOURCE)])
    nb.cells[0].outputs = [nbformat.v4.new_output("stream", text="hi")]
    nb.cells[0].execution_count = 3
    student = student_notebook(nb)
    assert student.cells[0].outputs == [] and student.cells[0].execution_count is None
    assert "BEGIN SOLUTION" not in student.cells[0].source


def test_notebooks_are_what_the_generator_writes():
    problems = stale_notebooks()
    assert not problems, "\n".join(problems) + "\nRun `python -m rlcourse.build_notebooks`."


def test_the_check_notices_a_hand_edited_notebook(tmp_path):
    (tmp_path / "solutions").mkdir()
    (tmp_path / "notebooks").mkdir()
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(SOURCE)])
    nbformat.write(nb, tmp_path / "solutions" / "09_x.ipynb")
    assert stale_notebooks(tmp_path) == ["notebooks/09_x.ipynb is out of date"]
    (tmp_path / "notebooks" / "10_orphan.ipynb").write_text("{}")
    assert "notebooks/10_orphan.ipynb has no source in solutions/" in stale_notebooks(tmp_path)


LESSON_NOTEBOOKS = sorted((REPO_ROOT / "solutions").glob("*.ipynb")) + sorted((REPO_ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", LESSON_NOTEBOOKS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_committed_notebooks_carry_no_outputs(path: Path):
    notebook = json.loads(path.read_text())
    for index, cell in enumerate(notebook["cells"]):
        if cell["cell_type"] == "code":
            assert not cell.get("outputs") and cell.get("execution_count") is None, \
                f"{path.name} cell {index} has outputs: clear them (or regenerate) before committing"
    assert "widgets" not in notebook.get("metadata", {}), f"{path.name} stores widget state"


@pytest.mark.parametrize("path", sorted((REPO_ROOT / "notebooks").glob("*.ipynb")), ids=lambda p: p.name)
def test_learner_notebooks_hold_no_solutions(path: Path):
    assert "BEGIN SOLUTION" not in path.read_text()


def test_every_lesson_has_both_notebooks():
    solutions = {p.name for p in (REPO_ROOT / "solutions").glob("*.ipynb")}
    notebooks = {p.name for p in (REPO_ROOT / "notebooks").glob("*.ipynb")}
    assert solutions and solutions == notebooks
