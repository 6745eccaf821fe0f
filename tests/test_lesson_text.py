"""The lessons' text as a learner reads it: no typed measured numbers, a word budget, pseudocode.

A measured number (a score, a time, env steps, a speed, a range over seeds) reaches a learner only through
``rlcourse.show_benchmark`` (which reads results/NN.json) or through what the notebook computes and prints; settings
are quoted from the configs in code font. So the lessons' markdown, and the string literals and comments of their
code cells, must not hold the shapes of a measured number (:data:`MEASURED`). What counts as prose: everything but
inline code (backticks) and maths ($...$), which hold settings, names and derivations. ``<details>`` blocks are
checked too; they only do not count towards the word budget.
"""

from __future__ import annotations

import io
import json
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LESSONS = sorted((ROOT / "solutions").glob("[0-9][0-9]_*.ipynb"))
ALGORITHM_LESSONS = [path for path in LESSONS if path.name[:2] in {"01", "02", "03", "04", "05", "06"}]
WORD_BUDGET = 4_500
"""visible words per lesson: markdown outside <details> (DESIGN.md)"""

_NUMBER = r"[+\-−]?\d[\d,]*(?:\.\d+)?"
_SCALE = r"(?:\s*(?:k|K|M|million|thousand))?"
_UNIT = r"(?:\s*(?:%|s\b|sec\w*|min\w*|hours?|mm\b|m\b|M\b|k\b|x\b|times\b))?"
_MONTHS = "January|February|March|April|June|July|August|September|October|November|December"
MEASURED: dict[str, str] = {
    "a date": rf"\b(?:{_MONTHS})\b|\bMay \d|\b20\d\d-\d\d-\d\d\b",
    "a seed's number": r"\bseeds?\s+(?:\d|of\s+\d)|\(seed \d",
    "a speed": rf"{_NUMBER}{_SCALE}\s*(?:env(?:ironment)?\s+|agent\s+|training\s+)?(?:steps?|frames|updates|games|episodes)"
               rf"\s*(?:a|per|each)\s+second|{_NUMBER}{_SCALE}\s*(?:steps|frames|updates)/s\b",
    "a count of env steps": rf"{_NUMBER}{_SCALE}\s+env(?:ironment)?\s+steps",
    "a range": rf"{_NUMBER}{_UNIT}\s+to\s+{_NUMBER}",
    "a range with a hyphen": r"(?<![\w.])\d[\d,]*(?:\.\d+)?\s*[-–]\s*\d[\d,]*(?:\.\d+)?\s*(?:%|s\b|min\w*|M\b|mm\b|times)"
                             r"|(?<![\w.])\d[\d,]*\.\d+\s*[-–]\s*\d[\d,]*\.\d+",
    "a signed decimal (a measured return)": r"(?<![\w.^])[+\-−]\d+\.\d+",
    "a decimal percentage": r"\d+\.\d+\s*%",
    "a measured ratio": r"\d+\.\d+\s*times\b",
    "an approximate measured value": r"\b(?:about|around|roughly|nearly|some|median of|mean of)\s+[+\-−±]\d",
}
"""the shapes of a measured number in prose: name -> regular expression"""


def prose(markdown: str) -> str:
    """A markdown cell's text without inline code, maths and link targets (those hold names and settings)."""
    text = re.sub(r"`[^`\n]*`", " ", markdown)
    text = re.sub(r"\$\$.*?\$\$", " ", text, flags=re.S)
    text = re.sub(r"\$[^$\n]*\$", " ", text)
    return re.sub(r"\]\([^)]*\)", "]", text)


def code_strings(source: str) -> str:
    """The string literals (but markup: an MJCF model's numbers are its geometry) and comments of a code cell (what
    it prints and says), one per line."""
    pieces = []
    try:
        for token in tokenize.generate_tokens(io.StringIO(source).readline):
            if token.type == tokenize.COMMENT or (token.type == tokenize.STRING and not _is_markup(token.string)):
                pieces.append(token.string)
    except (tokenize.TokenError, IndentationError, SyntaxError):
        return source
    return "\n".join(pieces)


def _is_markup(string: str) -> bool:
    """An MJCF or HTML string (its numbers are a model's sizes and positions, not measurements)."""
    return "<" in string and '="' in string


def measured_numbers(text: str) -> list[tuple[str, str]]:
    """(shape name, the text around it) for every shape of :data:`MEASURED` in ``text``."""
    found = []
    for name, pattern in MEASURED.items():
        for match in re.finditer(pattern, text):
            start = max(0, match.start() - 40)
            found.append((name, " ".join(text[start:match.end() + 20].split())))
    return found


def visible_words(cells: list[dict]) -> int:
    """Words of the markdown cells outside <details> blocks."""
    words = 0
    for cell in cells:
        if cell["cell_type"] == "markdown":
            text = re.sub(r"<details>.*?</details>", " ", "".join(cell["source"]), flags=re.S)
            words += len(text.split())
    return words


def _cells(path: Path) -> list[dict]:
    return json.loads(path.read_text())["cells"]


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.name[:2])
def test_a_lesson_types_no_measured_number(path):
    found = []
    for index, cell in enumerate(_cells(path)):
        source = "".join(cell["source"])
        text = prose(source if cell["cell_type"] == "markdown" else code_strings(source))
        found += [f"cell {index} ({cell['cell_type']}), {name}: ...{context}..." for name, context in measured_numbers(text)]
    assert not found, (f"{path.name} types measured numbers; show them with rlcourse.show_benchmark (results/), print "
                       "what the notebook measured, quote settings from the configs in code font, or say what to "
                       "expect in words:\n" + "\n".join(found))


@pytest.mark.parametrize("path", sorted((ROOT / "rlcourse" / "self_check").glob("lesson_*.py")), ids=lambda p: p.stem)
def test_a_self_check_types_no_measured_number(path):
    found = [f"{name}: ...{context}..." for name, context in measured_numbers(prose(code_strings(path.read_text())))]
    assert not found, (f"{path.name}'s questions and answers type measured numbers; say what to expect in words, or "
                       "point to the lesson's plots and results/:\n" + "\n".join(found))


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.name[:2])
def test_a_lesson_stays_within_its_word_budget(path):
    words = visible_words(_cells(path))
    assert words <= WORD_BUDGET, (f"{path.name} has {words:,} visible words (markdown outside <details>), more than "
                                  f"{WORD_BUDGET:,}: cut what reports, or move an optional derivation into <details>")


@pytest.mark.parametrize("path", ALGORITHM_LESSONS, ids=lambda p: p.name[:2])
def test_an_algorithm_lesson_shows_its_algorithm_as_numbered_pseudocode_before_its_exercises(path):
    cells = _cells(path)
    boxes = [i for i, c in enumerate(cells) if c["cell_type"] == "markdown" and "**Pseudocode" in "".join(c["source"])]
    assert boxes, f"{path.name} has no markdown cell with a **Pseudocode...** box"
    text = "".join(cells[boxes[0]]["source"])
    steps = re.findall(r"^\s*(?:>\s*)?\d+[.:]\s+\S", text, flags=re.M)
    assert len(steps) >= 4, f"{path.name}'s pseudocode has {len(steps)} numbered lines, fewer than 4"
    assert re.search(r"[Ee]xercise \d\.\d", text), f"{path.name}'s pseudocode names no exercise (Exercise N.M)"
    first_exercise = next(i for i, c in enumerate(cells) if c["cell_type"] == "code"
                          and "@rlcourse.exercise(" in "".join(c["source"]))
    assert boxes[0] < first_exercise, f"{path.name}'s pseudocode comes after its first exercise"


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.name[:2])
def test_a_lesson_shows_the_benchmark_through_the_helper(path):
    sources = ["".join(c["source"]) for c in _cells(path) if c["cell_type"] == "code"]
    assert any(f'show_benchmark("{path.name[:2]}"' in s for s in sources[:4]), (
        f"{path.name}'s frame does not show its benchmark numbers: call rlcourse.show_benchmark(\"{path.name[:2]}\") "
        "in one of its first code cells")


@pytest.mark.parametrize("sentence", [
    # what the issue found, as a learner meets it
    "a machine that plays fewer env steps in the 20 minutes (5 to 14 million on the machines measured)",
    "the agent plays about 1.6 times as many env steps a second",
    "the course's training ran 1.9-2.6 times as many env steps per second (4,400-8,800 against 2,300-3,700)",
    "REINFORCE reached it after 4.8M to 11.2M env steps",
    "Expect a few points above 0 (the benchmark: +4.0, median over 3 seeds, range +2.3 to +11.2)",
    "in the benchmark (seeds 100-104, a 2-core machine with nothing else running)",
    "91-98% on the hard one",
    "with 97.5% of the PD controller's return",
    "plain REINFORCE after 4 minutes scores about -20",
    "measured on December 17",
    "at 4,500 steps per second",
])
def test_the_shapes_catch_typed_measured_numbers(sentence):
    assert measured_numbers(sentence), sentence


@pytest.mark.parametrize("text", [
    "A game's return is points won minus points lost.",
    "The policy is a small MLP from the 6,400 inputs to a hidden layer of 200 ReLUs.",
    "**Exercise 1.2.** Walk backwards through the rewards; sections 3 and 4 use it.",
    "a 7-joint arm with 36 rangefinders, trained within 20 minutes to a mean return of 0 or more",
    "`TrainConfig(learning_rate=1e-3)` and $G_t = r_t + 0.99 G_{t+1}$",
    "Lesson 02 plays 10 games; the target is 97% of goals reached",
])
def test_the_shapes_leave_settings_facts_and_maths_alone(text):
    assert not measured_numbers(prose(text)), measured_numbers(prose(text))
