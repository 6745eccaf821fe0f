"""Write the learners' notebooks/ from the single source in solutions/.

Usage::

    python -m rlcourse.build_notebooks          # write notebooks/NN_name.ipynb from solutions/
    python -m rlcourse.build_notebooks --check  # exit 1 if notebooks/ is not what it would write

In a solution notebook, the lines between ``# BEGIN SOLUTION`` and ``# END SOLUTION`` (inside
a function body) become::

    # YOUR CODE HERE
    raise NotImplementedError

indented like the markers. Outputs and execution counts are dropped from the result.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

from rlcourse.paths import REPO_ROOT

BEGIN = "# BEGIN SOLUTION"
END = "# END SOLUTION"
STUB = ("# YOUR CODE HERE", "raise NotImplementedError")


class SolutionMarkerError(ValueError):
    """The solution markers in a notebook cell are malformed."""


def strip_solutions(source: str, where: str = "cell") -> str:
    """Replace every solution region in a code cell's ``source`` with the stub."""
    out: list[str] = []
    inside_since: int | None = None
    for number, line in enumerate(source.split("\n"), start=1):
        stripped = line.strip()
        if stripped == BEGIN:
            if inside_since is not None:
                raise SolutionMarkerError(f"{where}, line {number}: {BEGIN} inside a region opened on line {inside_since}")
            indent = line[: len(line) - len(line.lstrip())]
            if not indent:
                raise SolutionMarkerError(f"{where}, line {number}: a solution region must sit inside a function body "
                                          "(indented), so that the stub can raise NotImplementedError")
            out.extend(indent + stub for stub in STUB)
            inside_since = number
        elif stripped == END:
            if inside_since is None:
                raise SolutionMarkerError(f"{where}, line {number}: {END} without {BEGIN}")
            inside_since = None
        elif inside_since is None:
            out.append(line)
    if inside_since is not None:
        raise SolutionMarkerError(f"{where}: {BEGIN} on line {inside_since} has no {END}")
    return "\n".join(out)


def student_notebook(solution: nbformat.NotebookNode, name: str = "notebook") -> nbformat.NotebookNode:
    """The learner's version of a solution notebook: solutions stubbed, outputs dropped."""
    notebook = nbformat.from_dict(solution)
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type == "code":
            cell.source = strip_solutions(cell.source, where=f"{name}, cell {index}")
            cell.outputs = []
            cell.execution_count = None
    notebook.metadata.pop("widgets", None)
    return notebook


def render(notebook: nbformat.NotebookNode) -> str:
    return nbformat.writes(notebook) + "\n"


def expected_notebooks(root: Path = REPO_ROOT) -> dict[Path, str]:
    """What notebooks/ should hold: path -> file text, one per solutions/*.ipynb."""
    expected = {}
    for path in sorted((root / "solutions").glob("*.ipynb")):
        solution = nbformat.read(path, as_version=4)
        expected[root / "notebooks" / path.name] = render(student_notebook(solution, name=f"solutions/{path.name}"))
    return expected


def stale_notebooks(root: Path = REPO_ROOT) -> list[str]:
    """Reasons notebooks/ differs from what the generator writes (empty when up to date)."""
    expected = expected_notebooks(root)
    problems = [f"{p.relative_to(root)} is out of date" for p, text in expected.items()
                if not p.is_file() or p.read_text() != text]
    problems += [f"{p.relative_to(root)} has no source in solutions/"
                 for p in sorted((root / "notebooks").glob("*.ipynb")) if p not in expected]
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rlcourse.build_notebooks", description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="only check that notebooks/ is up to date")
    args = parser.parse_args(argv)
    if args.check:
        problems = stale_notebooks()
        for problem in problems:
            print(problem)
        if problems:
            print("Run `python -m rlcourse.build_notebooks` to regenerate notebooks/ from solutions/.")
            return 1
        print("notebooks/ is up to date with solutions/.")
        return 0
    (REPO_ROOT / "notebooks").mkdir(exist_ok=True)
    for path, text in expected_notebooks().items():
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
            print(f"wrote {path.relative_to(REPO_ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
