"""The self-check quizzes: the grading, and every lesson's quiz against its solution notebook."""

from __future__ import annotations

import importlib
import re

import nbformat
import pytest

from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Test quiz", (
    Question("Which?", answer="b", explanation="because b.", choices={"a": "A", "b": "B", "c": "C"}, hint="reread 1"),
    Question("How many?", answer=0.25, explanation="a quarter.", tolerance=0.01),
))
GRADE_CALL = re.compile(r"\b(lesson_\d\d)\.(QUIZ|FIND_THE_BUG)\.grade\((\w+)")
LESSONS = sorted(path.name for path in (REPO_ROOT / "solutions").glob("*.ipynb"))


def test_right_answers_are_right_and_say_why(capsys):
    result = QUIZ.grade({1: "b", 2: 0.255})
    assert result.all_right and result.right == 2
    out = capsys.readouterr().out
    assert "2 of 2 right" in out and "because b." in out and "a quarter." in out


@pytest.mark.parametrize("answers, statuses", [
    ({1: "a", 2: 0.3}, ["not yet", "not yet"]),           # the wrong choice, a number out of tolerance
    ({1: "(b)"}, ["right", "not answered"]),
    ({1: "d", 2: "0.25"}, ["not yet", "not yet"]),         # not a choice; a string is not a number
    ({2: float("nan")}, ["not answered", "not yet"]),
    ({1: True, 2: True}, ["not yet", "not yet"]),           # a bool is neither a letter nor a number
    ({}, ["not answered", "not answered"]),
])
def test_wrong_or_missing_answers_are_not_right(answers, statuses):
    result = QUIZ.grade(answers, show=False)
    assert list(result.statuses.values()) == statuses
    assert not result.all_right


def test_letters_in_any_case_and_in_brackets_are_read():
    assert QUIZ.grade({1: "B", 2: 0.25}, show=False).all_right
    assert QUIZ.grade({1: " (b) ", 2: 0.25}, show=False).all_right


def test_a_wrong_answer_gets_the_hint_not_the_explanation():
    result = QUIZ.grade({1: "c"}, show=False)
    assert result.messages[1] == "reread 1"
    assert "because" not in str(result)


def test_an_unfinished_answers_function_counts_as_nothing_answered():
    def my_answers():
        raise NotImplementedError

    result = QUIZ.grade(my_answers, show=False)
    assert set(result.statuses.values()) == {"not answered"}


@pytest.mark.parametrize("answers, error, words", [
    ({3: "a"}, KeyError, "numbered 1 to 2"),
    ({"x": "a"}, KeyError, "no question 'x'"),
    (["b", 0.25], TypeError, "must be a dict"),
])
def test_bad_answers_are_clear_errors(answers, error, words):
    with pytest.raises(error, match=words):
        QUIZ.grade(answers, show=False)


def test_a_question_must_have_a_valid_answer():
    with pytest.raises(ValueError, match="not one of the choices"):
        Question("?", answer="d", explanation="", choices={"a": "A"})
    with pytest.raises(ValueError, match="needs a number"):
        Question("?", answer="a", explanation="")


def test_markdown_lists_questions_and_choices():
    text = QUIZ._repr_markdown_()
    assert "1. Which?" in text and "**(b)** B" in text and "2. How many? *(a number)*" in text


def _answer_functions(path):
    """{(module, quiz name): the solution's answers} from the notebook's grading cells."""
    notebook = nbformat.read(path, as_version=4)
    found = {}
    for cell in notebook.cells:
        if cell.cell_type != "code":
            continue
        for module_name, quiz_name, function_name in GRADE_CALL.findall(cell.source):
            module = importlib.import_module(f"rlcourse.self_check.{module_name}")
            namespace = {module_name: module}
            definition = cell.source.split(f"{module_name}.{quiz_name}.grade(")[0]
            exec(compile(definition, f"{path.name}", "exec"), namespace)  # noqa: S102 (our own notebook)
            found[module_name, quiz_name] = (getattr(module, quiz_name), namespace[function_name])
    return found


@pytest.mark.parametrize("name", LESSONS)
def test_every_lesson_has_a_self_check_that_its_solution_answers(name):
    found = _answer_functions(REPO_ROOT / "solutions" / name)
    module_name = f"lesson_{name[:2]}"
    assert (module_name, "QUIZ") in found, f"{name} has no self-check cell calling {module_name}.QUIZ.grade(...)"
    if name[:2] != "00":  # every algorithm lesson also has a find-the-bug exercise: a planted bug to fix in code
        source = "".join(cell.source for cell in nbformat.read(REPO_ROOT / "solutions" / name, as_version=4).cells
                         if cell.cell_type == "code")
        assert "rlcourse.check_fix(" in source and "# BEGIN FIX" in source, f"{name} has no find-the-bug in code"
    for (_, quiz_name), (quiz, answers) in found.items():
        if quiz_name == "QUIZ":
            assert 3 <= len(quiz.questions) <= 5, f"{name}: a self-check has three to five questions"
        result = quiz.grade(answers, show=False)
        assert result.all_right, f"{name} {quiz_name}: the solution's answers are not all right:\n{result}"


@pytest.mark.parametrize("name", LESSONS)
def test_the_learners_notebook_leaves_the_answers_to_the_learner(name):
    found = _answer_functions(REPO_ROOT / "notebooks" / name)
    assert found, f"notebooks/{name} has no self-check cell"
    for quiz, answers in found.values():
        assert quiz.grade(answers, show=False).right == 0


def test_the_quiz_can_be_answered_by_clicking_with_the_same_grading():
    # issue 45: buttons (ipywidgets) beside the my_answers() dict, marked by the same Question.judge
    quiz = Quiz("Self-check", (Question("Pick b", "b", "because b", choices={"a": "A", "b": "B `code`"}, hint="reread"),
                               Question("How much?", 0.5, "half", tolerance=0.01)))
    panel = quiz.buttons()
    rows = panel.children[1:-1]
    score = panel.children[-1]
    assert "0 of 2 right" in score.value
    (_, a, b), _verdict = rows[0].children[0].children, rows[0].children[1]
    assert (a.description, b.description) == ("(a)", "(b)") and b.tooltip == "B code"
    a.click()
    assert a.button_style == "warning" and "0 of 2 right" in score.value
    b.click()
    assert b.button_style == "success" and a.button_style == "" and "1 of 2 right" in score.value
    _, box, check = rows[1].children[0].children
    box.value = "0.3"
    check.click()
    assert check.button_style == "warning" and "1 of 2 right" in score.value
    box.value = "0.505"
    check.click()
    assert check.button_style == "success" and "2 of 2 right" in score.value
    assert quiz.grade({1: "b", 2: 0.505}, show=False).all_right  # the scripted path agrees
