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
