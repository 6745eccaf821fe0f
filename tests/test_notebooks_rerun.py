"""Every solution notebook runs top to bottom, then again in the same kernel, from a foreign folder.

nbval runs the learners' notebooks (notebooks/) once each in a fresh kernel; this test runs the
solution notebooks in quick mode twice in one kernel with the working directory somewhere else,
which catches cells that only work once (a file that already exists, a registered name, a
recording that merges with the last one) or only from the repository folder. Every exercise check
there must pass (``RLCOURSE_STRICT_CHECKS=all`` makes a failed or unfinished one raise).
"""

import nbclient
import nbformat
import pytest

from rlcourse.paths import REPO_ROOT

SOLUTIONS = sorted((REPO_ROOT / "solutions").glob("*.ipynb"))


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.name)
def test_runs_twice_in_one_kernel_from_another_folder(path, tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_STRICT_CHECKS", "all")  # the kernel inherits it: every check must pass
    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    with client.setup_kernel():
        for run in (1, 2):
            for index, cell in enumerate(notebook.cells):
                if cell.cell_type == "code":
                    try:
                        client.execute_cell(cell, index)
                    except nbclient.exceptions.CellExecutionError as error:
                        pytest.fail(f"{path.name}, run {run}, cell {index} failed:\n{str(error)[-2000:]}")
    assert not list(tmp_path.iterdir()), "the notebook wrote into the working directory; write under rlcourse.runs_dir()"


def _run_until_a_cell_fails(notebook, folder) -> str | None:
    """Run ``notebook``'s code cells in order; the error text of the first that fails, or None."""
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(folder)}})
    with client.setup_kernel():
        for index, cell in enumerate(notebook.cells):
            if cell.cell_type == "code":
                try:
                    client.execute_cell(cell, index)
                except nbclient.exceptions.CellExecutionError as error:
                    return str(error)
    return None


@pytest.mark.parametrize("broken", ["wrong answer", "not done"])
def test_a_solution_whose_check_fails_or_is_not_done_fails_the_tests(broken, tmp_path, monkeypatch):
    """The strict checks are what make CI fail when a solution breaks: break lesson 00's on purpose."""
    monkeypatch.setenv("RLCOURSE_STRICT_CHECKS", "all")
    notebook = nbformat.read(REPO_ROOT / "solutions" / "00_tour.ipynb", as_version=4)
    solved = "    return float(np.sum(rewards * gamma ** np.arange(len(rewards))))\n"
    [cell] = [c for c in notebook.cells if c.cell_type == "code" and solved in c.source]
    body = "    return float(np.sum(rewards))\n" if broken == "wrong answer" else "    raise NotImplementedError\n"
    cell.source = cell.source.replace(solved, body)
    error = _run_until_a_cell_fails(notebook, tmp_path)
    assert error is not None, "the broken solution ran through: its check did not raise under strict checks"
    assert "ExerciseCheckError" in error
    assert ("case 1 differs" if broken == "wrong answer" else "not done yet") in error
