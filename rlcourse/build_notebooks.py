"""Write the learners' notebooks/ from the single source in solutions/.

Usage::

    python -m rlcourse.build_notebooks          # write notebooks/NN_name.ipynb from solutions/
    python -m rlcourse.build_notebooks --check  # exit 1 if notebooks/ is not what it would write
    python -m rlcourse.build_notebooks --force  # also replace notebooks you edited (a copy is kept)

In a solution notebook, the lines between ``# BEGIN SOLUTION`` and ``# END SOLUTION`` (inside
a function body) become::

    # YOUR CODE HERE
    raise NotImplementedError

indented like the markers. Outputs and execution counts are dropped from the result. A line
that looks like a marker but is not exactly one (``# BEGIN SOLUTIONS``, ``#END SOLUTION``,
``# BEGIN_SOLUTION``, nbgrader's ``### BEGIN SOLUTION``, a marker after code on its line) is an
error, so a mistyped pair can never copy a solution into notebooks/.

A find-the-bug exercise gives the learner working code with a planted bug to find and fix. In the
solution, the fixed lines sit between ``# BEGIN FIX`` and ``# END FIX``, followed in the same region
by the planted lines, each written as a comment ``# BUG: <line>`` at the markers' indentation::

        # BEGIN FIX
        targets = rewards + gamma * (1 - terminated) * next_values
        # BUG: targets = rewards + gamma * next_values
        # END FIX

The learner's notebook gets the planted lines as plain code, with no marker and no comment: nothing
says where the bug is. The solution keeps both, so its reader sees what was planted.

The generator never destroys a learner's work. Each notebook it writes carries, in its metadata,
a fingerprint of its cells' sources; a notebook whose sources no longer match (a learner wrote
exercises in it) is left as it is unless ``--force`` is given, and then a copy is kept in
``runs/kept_notebooks/`` first. Files are written atomically.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
import sys
from datetime import datetime
from pathlib import Path

import nbformat

from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.paths import REPO_ROOT, runs_dir

BEGIN = "# BEGIN SOLUTION"
END = "# END SOLUTION"
STUB = ("# YOUR CODE HERE", "raise NotImplementedError")
BEGIN_FIX = "# BEGIN FIX"
END_FIX = "# END FIX"
BUG_PREFIX = "# BUG: "
# A comment that names a solution or fix marker, anywhere on a line: anything of this shape must be a line of exactly
# BEGIN or END (or BEGIN_FIX or END_FIX). "begin"/"end" may be followed by anything but a letter ("BEGIN_SOLUTION",
# "END-SOLUTION"), "#" may be repeated ("### BEGIN SOLUTION", nbgrader's).
MARKER_LIKE = re.compile(r"#[#\s]*(begin|end)(?![a-z]).*(solution|fix)", re.IGNORECASE)
# A planted line of a fix region, or something that looks like one.
BUG_LIKE = re.compile(r"^#+\s*bug\s*:", re.IGNORECASE)


class SolutionMarkerError(ValueError):
    """The solution markers in a notebook cell are malformed."""


class SolutionNotebookError(ValueError):
    """A notebook in solutions/ cannot be read."""


def strip_solutions(source: str, where: str = "cell") -> str:
    """Replace every solution region in a code cell's ``source`` with the stub, and every fix region with its
    planted lines (its ``# BUG: `` comments, uncommented)."""
    out: list[str] = []
    region: tuple[str, int, str] | None = None  # the marker that opened it, its line number, its indentation
    planted = 0
    for number, line in enumerate(source.split("\n"), start=1):
        stripped = line.strip()
        indent = line[: len(line) - len(line.lstrip())]
        if stripped in (BEGIN, BEGIN_FIX):
            if region is not None:
                raise SolutionMarkerError(f"{where}, line {number}: {stripped} inside a region opened on line "
                                          f"{region[1]}")
            if not indent:
                raise SolutionMarkerError(f"{where}, line {number}: a {stripped} region must sit inside a function "
                                          "body (indented), so that the stub can raise NotImplementedError")
            if stripped == BEGIN:
                out.extend(indent + stub for stub in STUB)
            region, planted = (stripped, number, indent), 0
        elif stripped in (END, END_FIX):
            opening = BEGIN if stripped == END else BEGIN_FIX
            if region is None or region[0] != opening:
                raise SolutionMarkerError(f"{where}, line {number}: {stripped} without {opening}")
            if stripped == END_FIX and not planted:
                raise SolutionMarkerError(f"{where}, line {region[1]}: a {BEGIN_FIX} region needs its planted "
                                          f"lines, each written '{BUG_PREFIX}<line>', before {END_FIX}")
            region = None
        elif MARKER_LIKE.search(stripped):
            raise SolutionMarkerError(f"{where}, line {number}: {stripped!r} looks like a solution marker but is not one: "
                                      f"write "
                                      f"exactly {BEGIN!r} and {END!r} (or {BEGIN_FIX!r} and {END_FIX!r}), each on a "
                                      "line of its own")
        elif BUG_LIKE.match(stripped):
            if region is None or region[0] != BEGIN_FIX:
                raise SolutionMarkerError(f"{where}, line {number}: {stripped!r} is a planted line outside a "
                                          f"{BEGIN_FIX} ... {END_FIX} region")
            if not line.startswith(region[2] + BUG_PREFIX):
                raise SolutionMarkerError(f"{where}, line {number}: write a planted line as '{BUG_PREFIX}<line>' at "
                                          f"the indentation of its {BEGIN_FIX} marker, got {line!r}")
            out.append(region[2] + line[len(region[2] + BUG_PREFIX):])
            planted += 1
        elif region is None:
            out.append(line)
    if region is not None:
        closing = END if region[0] == BEGIN else END_FIX
        raise SolutionMarkerError(f"{where}: {region[0]} on line {region[1]} has no {closing}")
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
    notebook.metadata["rlcourse"] = {"generated_from": f"solutions/{Path(name).name}",
                                     "sources_sha256": sources_fingerprint(notebook)}
    return notebook


def sources_fingerprint(notebook: nbformat.NotebookNode) -> str:
    """A hash of every cell's type and source: what a learner changes when they write in a notebook."""
    cells = [[cell.cell_type, cell.source] for cell in notebook.cells]
    return hashlib.sha256(json.dumps(cells).encode()).hexdigest()


def has_learner_edits(path: Path, expected_text: str) -> bool:
    """True when the notebook at ``path`` holds sources the generator did not write (a learner's work).

    A notebook the generator wrote is recognised by its fingerprint (outputs do not count: they
    come back when the cells run). One without a fingerprint, or that does not load, counts as
    edited unless its sources are those of ``expected_text``.
    """
    try:
        current = nbformat.reads(path.read_text(), as_version=4)
    except Exception:
        return True
    recorded = current.metadata.get("rlcourse", {}).get("sources_sha256")
    fingerprint = sources_fingerprint(current)
    if recorded is not None and fingerprint == recorded:
        return False
    return fingerprint != sources_fingerprint(nbformat.reads(expected_text, as_version=4))


def render(notebook: nbformat.NotebookNode) -> str:
    return nbformat.writes(notebook) + "\n"


def expected_notebooks(root: Path = REPO_ROOT) -> dict[Path, str]:
    """What notebooks/ should hold: path -> file text, one per solutions/*.ipynb."""
    expected = {}
    for path in sorted((root / "solutions").glob("*.ipynb")):
        try:
            solution = nbformat.read(path, as_version=4)
        except Exception as error:  # not JSON, not a notebook, unreadable
            raise SolutionNotebookError(
                f"solutions/{path.name} is not a readable notebook ({type(error).__name__}: {str(error)[:200]}): "
                f"fix it (git diff solutions/{path.name} shows what changed), or restore it with "
                f"git checkout solutions/{path.name}") from None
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


def write_notebooks(root: Path = REPO_ROOT, force: bool = False) -> list[str]:
    """Write notebooks/ from solutions/, never over a learner's edits unless ``force``; return what it did.

    Returns:
        One line per notebook written, kept or replaced (with where the learner's copy went).
    """
    (root / "notebooks").mkdir(exist_ok=True)
    done = []
    for path, text in expected_notebooks(root).items():
        name = path.relative_to(root)
        if path.is_file() and path.read_text() == text:
            continue
        if path.is_file() and has_learner_edits(path, text):
            if not force:
                done.append(f"kept {name}: it holds your edits. Its new version was not written; run again "
                            f"with --force to write it (a copy of yours is kept in runs/kept_notebooks/ first).")
                continue
            stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
            copy = runs_dir("kept_notebooks") / f"{path.stem}-{stamp}{path.suffix}"
            shutil.copy2(path, copy)
            atomic_write_bytes(path, text.encode())
            done.append(f"wrote {name}; your edited copy is in {copy}")
            continue
        atomic_write_bytes(path, text.encode())
        done.append(f"wrote {name}")
    return done


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rlcourse.build_notebooks", description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="only check that notebooks/ is up to date")
    parser.add_argument("--force", action="store_true",
                        help="also replace notebooks that hold your edits (each is copied to runs/kept_notebooks/ first)")
    args = parser.parse_args(argv)
    try:
        if args.check:
            problems = stale_notebooks(REPO_ROOT)
            for problem in problems:
                print(problem)
            if problems:
                print("Run `python -m rlcourse.build_notebooks` to regenerate notebooks/ from solutions/.")
                return 1
            print("notebooks/ is up to date with solutions/.")
            return 0
        done = write_notebooks(REPO_ROOT, force=args.force)
    except (SolutionMarkerError, SolutionNotebookError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a read-only notebooks/, a full disk
        where = Path(error.filename).parent if error.filename else REPO_ROOT / "notebooks"
        print(f"error: cannot write into {where} ({type(error).__name__}: {error.strerror or error}): make it "
              "writable (or free some space) and run again.", file=sys.stderr)
        return 2
    for line in done:
        print(line)
    return 1 if any(line.startswith("kept ") for line in done) else 0

if __name__ == "__main__":
    sys.exit(main())
