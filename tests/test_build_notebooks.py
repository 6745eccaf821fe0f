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


# ---- the generator never destroys a learner's work ----------------------------------------------
def course(tmp_path: Path, source: str = SOURCE) -> Path:
    """A course folder with one solution notebook, and its learner's notebook generated."""
    from rlcourse.build_notebooks import write_notebooks

    (tmp_path / "solutions").mkdir(exist_ok=True)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# Lesson"), nbformat.v4.new_code_cell(source)])
    nbformat.write(nb, tmp_path / "solutions" / "09_x.ipynb")
    write_notebooks(tmp_path)
    return tmp_path / "notebooks" / "09_x.ipynb"


def edit_solution(root: Path, text: str) -> None:
    path = root / "solutions" / "09_x.ipynb"
    nb = nbformat.read(path, as_version=4)
    nb.cells[0].source = text
    nbformat.write(nb, path)


def test_an_untouched_notebook_is_updated_when_its_solution_changes(tmp_path, monkeypatch):
    from rlcourse.build_notebooks import write_notebooks

    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    learner = course(tmp_path)
    nb = nbformat.read(learner, as_version=4)
    nb.cells[1].outputs = [nbformat.v4.new_output("stream", text="ran")]  # run, not edited
    nbformat.write(nb, learner)
    edit_solution(tmp_path, "# Lesson, revised")
    assert write_notebooks(tmp_path) == ["wrote notebooks/09_x.ipynb"]
    assert nbformat.read(learner, as_version=4).cells[0].source == "# Lesson, revised"
    assert stale_notebooks(tmp_path) == []


def test_a_learners_edits_are_kept_and_force_keeps_a_copy(tmp_path, monkeypatch):
    from rlcourse.build_notebooks import write_notebooks

    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    learner = course(tmp_path)
    nb = nbformat.read(learner, as_version=4)
    nb.cells[1].source = nb.cells[1].source.replace("raise NotImplementedError", "return x + 1  # mine")
    nbformat.write(nb, learner)
    mine = learner.read_text()
    edit_solution(tmp_path, "# Lesson, revised")

    [line] = write_notebooks(tmp_path)
    assert line.startswith("kept notebooks/09_x.ipynb") and "--force" in line
    assert learner.read_text() == mine  # not a byte changed

    [line] = write_notebooks(tmp_path, force=True)
    [copy] = (tmp_path / "runs" / "kept_notebooks").iterdir()
    assert copy.read_text() == mine and str(copy) in line
    assert "# mine" not in learner.read_text() and stale_notebooks(tmp_path) == []


def test_the_command_says_when_it_kept_a_notebook(tmp_path, monkeypatch, capsys):
    from rlcourse import build_notebooks

    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    monkeypatch.setattr(build_notebooks, "REPO_ROOT", tmp_path)
    learner = course(tmp_path)
    learner.write_text(learner.read_text().replace("raise NotImplementedError", "return 1"))
    mine = learner.read_text()
    edit_solution(tmp_path, "# Lesson, revised")
    assert build_notebooks.main([]) == 1
    assert "kept notebooks/09_x.ipynb: it holds your edits" in capsys.readouterr().out
    assert learner.read_text() == mine
    assert build_notebooks.main(["--force"]) == 0
    assert "your edited copy is in" in capsys.readouterr().out


def test_a_notebook_that_does_not_load_counts_as_the_learners(tmp_path, monkeypatch):
    from rlcourse.build_notebooks import write_notebooks

    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    learner = course(tmp_path)
    learner.write_text('{"cells": [ half a notebook')
    assert write_notebooks(tmp_path)[0].startswith("kept ")
    assert learner.read_text() == '{"cells": [ half a notebook'


def test_notebooks_are_written_atomically(tmp_path, monkeypatch):
    from rlcourse import build_notebooks

    learner = course(tmp_path)
    before = learner.read_text()
    edit_solution(tmp_path, "# Lesson, revised")

    def crash(path, data):
        raise OSError("disk full")

    monkeypatch.setattr(build_notebooks, "atomic_write_bytes", crash)
    with pytest.raises(OSError):
        build_notebooks.write_notebooks(tmp_path)
    assert learner.read_text() == before
    assert build_notebooks.atomic_write_bytes is crash  # the generator writes through the atomic helper only


@pytest.mark.parametrize("begin,end", [("# BEGIN SOLUTIONS", "# END SOLUTIONS"), ("#BEGIN SOLUTION", "#END SOLUTION"),
                                       ("# begin solution", "# end solution"), ("# BEGIN  SOLUTION", "# END  SOLUTION")])
def test_mistyped_markers_are_refused_even_in_matching_pairs(begin, end):
    source = f"def f(x):\n    {begin}\n    return x + 1  # the answer\n    {end}\n"
    with pytest.raises(SolutionMarkerError, match="looks like a solution marker"):
        strip_solutions(source)


def test_a_mistyped_pair_fails_the_generator_and_the_check(tmp_path, capsys, monkeypatch):
    from rlcourse import build_notebooks

    source = "def f(x):\n    # BEGIN SOLUTIONS\n    return x + 1\n    # END SOLUTIONS\n"
    with pytest.raises(SolutionMarkerError):
        course(tmp_path, source)
    monkeypatch.setattr(build_notebooks, "REPO_ROOT", tmp_path)
    assert build_notebooks.main([]) == 2 and build_notebooks.main(["--check"]) == 2
    assert "looks like a solution marker" in capsys.readouterr().err
    assert not (tmp_path / "notebooks" / "09_x.ipynb").exists()


# ---- issue 44: near-miss markers (an underscore, nbgrader's ###, a marker after code) never leak a solution ---------
NEAR_MISSES = [("# BEGIN_SOLUTION", "# END_SOLUTION"), ("### BEGIN SOLUTION", "### END SOLUTION"),
               ("# BEGIN-SOLUTION", "# END-SOLUTION"), ("## BEGIN SOLUTION ##", "## END SOLUTION ##"),
               ("x = 0  # BEGIN SOLUTION", "x = 1  # END SOLUTION")]


@pytest.mark.parametrize("begin,end", NEAR_MISSES)
def test_near_miss_markers_are_refused(begin, end):
    source = f"def f(x):\n    {begin}\n    return x + 1  # the answer\n    {end}\n"
    with pytest.raises(SolutionMarkerError, match="looks like a solution marker but is not one"):
        strip_solutions(source)


@pytest.mark.parametrize("begin,end", NEAR_MISSES[:2])
def test_a_near_miss_pair_fails_the_generator_and_the_check_and_copies_nothing(begin, end, tmp_path, capsys,
                                                                               monkeypatch):
    from rlcourse import build_notebooks

    (tmp_path / "solutions").mkdir()
    solution = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
        f"def f(x):\n    {begin}\n    return x + 1  # the answer\n    {end}\n")])
    nbformat.write(solution, tmp_path / "solutions" / "09_x.ipynb")
    monkeypatch.setattr(build_notebooks, "REPO_ROOT", tmp_path)
    assert build_notebooks.main([]) == 2 and build_notebooks.main(["--check"]) == 2
    assert "looks like a solution marker" in capsys.readouterr().err
    assert not (tmp_path / "notebooks" / "09_x.ipynb").exists()


def test_comments_that_only_mention_a_solution_are_not_markers():
    source = "def f(x):\n    # the endpoint of the solution is x\n    # beginners: see the solution below\n    return x\n"
    assert strip_solutions(source) == source


# ---- issue 44, item 13: a broken solution notebook and a read-only notebooks/ are one line each --------------------
def test_invalid_json_in_solutions_is_named_with_how_to_fix_it(tmp_path, capsys, monkeypatch):
    from rlcourse import build_notebooks

    (tmp_path / "solutions").mkdir()
    (tmp_path / "solutions" / "09_x.ipynb").write_text('{"cells": [ half a notebook')
    monkeypatch.setattr(build_notebooks, "REPO_ROOT", tmp_path)
    for argv in ([], ["--check"]):
        assert build_notebooks.main(argv) == 2
        err = capsys.readouterr().err
        assert "solutions/09_x.ipynb is not a readable notebook (NotJSONError" in err
        assert "git checkout solutions/09_x.ipynb" in err and "Traceback" not in err


def test_a_read_only_notebooks_folder_is_one_line(tmp_path, capsys, monkeypatch):
    from rlcourse import build_notebooks

    course(tmp_path)
    edit_solution(tmp_path, "# Lesson, revised")
    temporary = tmp_path / "notebooks" / ".09_x.ipynb.tmp-1-x.ipynb"

    def read_only(path, data):  # what mkstemp meets in a read-only folder (even for root, which chmod cannot stop)
        raise PermissionError(13, "Permission denied", str(temporary))

    monkeypatch.setattr(build_notebooks, "atomic_write_bytes", read_only)
    monkeypatch.setattr(build_notebooks, "REPO_ROOT", tmp_path)
    assert build_notebooks.main([]) == 2
    err = capsys.readouterr().err
    assert f"error: cannot write into {tmp_path / 'notebooks'} (PermissionError: Permission denied)" in err
    assert "make it writable" in err and "Traceback" not in err


FIX_SOURCE = '''def targets(rewards, next_values, terminated, gamma):
    """TD targets."""
    # BEGIN FIX
    return rewards + gamma * (1 - terminated) * next_values
    # BUG: return rewards + gamma * next_values
    # END FIX
'''


def test_a_fix_region_gives_the_learner_the_planted_lines_with_nothing_to_say_where_they_are():
    out = strip_solutions(FIX_SOURCE)
    assert out == ('def targets(rewards, next_values, terminated, gamma):\n    """TD targets."""\n'
                   "    return rewards + gamma * next_values\n")
    assert "FIX" not in out and "BUG" not in out and "terminated) *" not in out


@pytest.mark.parametrize("source,message", [
    ("def f(x):\n    # BEGIN FIX\n    return x\n    # END FIX\n", "needs its planted lines"),
    ("def f(x):\n    # BEGIN FIX\n    return x\n    # BUG: return -x\n", "has no # END FIX"),
    ("def f(x):\n    # BEGIN FIX\n    return x\n    # BUG: return -x\n    # END SOLUTION\n", "without # BEGIN SOLUTION"),
    ("def f(x):\n    return x\n    # BUG: return -x\n", "outside a # BEGIN FIX"),
    ("def f(x):\n    # BEGIN FIX\n    return x\n    #BUG: return -x\n    # END FIX\n", "write a planted line as"),
    ("def f(x):\n    # BEGIN FIX\n    return x\n      # BUG: return -x\n    # END FIX\n", "write a planted line as"),
    ("def f(x):\n    # BEGIN FIXES\n    return x\n    # END FIX\n", "looks like a solution marker"),
    ("def f(x):\n    # BEGIN FIX\n    # BEGIN SOLUTION\n    return x\n    # END SOLUTION\n    # END FIX\n",
     "inside a region opened on line 2"),
])
def test_a_malformed_fix_region_is_an_error_that_says_what_to_write(source, message):
    with pytest.raises(SolutionMarkerError, match=message):
        strip_solutions(source)
