"""Self-checks: short quizzes that say right or wrong, and the find-the-bug exercises.

Each lesson's questions live in ``rlcourse.self_check.lesson_NN`` as :class:`Quiz` objects
(``QUIZ``, and in an algorithm lesson ``FIND_THE_BUG`` with the planted bug's run). In a lesson::

    from rlcourse.self_check import lesson_01
    lesson_01.QUIZ                      # a cell ending in a quiz shows its questions

    def my_answers() -> dict:
        \"\"\"Your answers: {question number: a choice letter, or a number}.\"\"\"
        # BEGIN SOLUTION
        return {1: "b", 2: 0.25}
        # END SOLUTION

    lesson_01.QUIZ.grade(my_answers)    # says, per question, right (and why) or not yet (a hint)

In JupyterLab the cell that shows a quiz also gives buttons under its questions (a choice letter
to click, or a number to type): a click is marked by the same :meth:`Question.judge` as
:meth:`Quiz.grade`, with the same explanation or hint. The ``my_answers()`` dict stays the
scripted path, the one the tests grade.

The answers sit in the library, not in the notebook, so that reading the lesson does not give
them away; a learner who opens this package finds them, as they would a textbook's back pages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

RIGHT, WRONG, UNANSWERED = "right", "not yet", "not answered"


@dataclass(frozen=True)
class Question:
    """One question: multiple choice (``choices`` given) or a number (``choices`` None).

    Attributes:
        text: the question, in Markdown.
        answer: the right choice's letter, or the right number.
        explanation: why that is the answer (Markdown), shown once it is answered right.
        choices: letter -> the choice's text (Markdown); None for a question answered by a number.
        tolerance: for a number, how far from ``answer`` still counts as right.
        hint: shown when the answer is wrong; it points at the section to reread, not the answer.
    """

    text: str
    answer: str | float
    explanation: str
    choices: Mapping[str, str] | None = None
    tolerance: float = 0.0
    hint: str = ""

    def __post_init__(self):
        if self.choices is not None:
            if not self.choices or self.answer not in self.choices:
                raise ValueError(f"the answer {self.answer!r} is not one of the choices {list(self.choices)}")
        elif isinstance(self.answer, str) or not math.isfinite(float(self.answer)):
            raise ValueError(f"a question without choices needs a number as its answer, got {self.answer!r}")
        if self.tolerance < 0:
            raise ValueError(f"tolerance must be >= 0, got {self.tolerance!r}")

    def judge(self, given) -> tuple[str, str]:
        """(status, message) for the answer ``given``: status is "right", "not yet" or "not answered"."""
        if given is None or (isinstance(given, str) and not given.strip()):
            return UNANSWERED, "not answered yet."
        if self.choices is not None:
            letter = str(given).strip().lower().rstrip(")").lstrip("(")
            letters = [str(key).lower() for key in self.choices]
            if letter not in letters:
                return WRONG, f"{given!r} is not one of the choices: answer with one of {', '.join(map(repr, self.choices))}."
            if letter == str(self.answer).lower():
                return RIGHT, self.explanation
            return WRONG, self.hint or "not this one: reread the section and try again."
        if isinstance(given, bool) or not isinstance(given, (int, float)) and not hasattr(given, "__float__"):
            return WRONG, f"this question asks for a number, got {given!r}."
        value = float(given)
        if not math.isfinite(value):
            return WRONG, f"this question asks for a finite number, got {given!r}."
        if abs(value - float(self.answer)) <= self.tolerance + 1e-12 * max(1.0, abs(float(self.answer))):
            return RIGHT, self.explanation
        return WRONG, self.hint or "not this number: reread the section and try again."


@dataclass(frozen=True)
class QuizResult:
    """What :meth:`Quiz.grade` found: ``statuses[number]`` is "right", "not yet" or "not answered"."""

    title: str
    statuses: dict[int, str]
    messages: dict[int, str]

    @property
    def right(self) -> int:
        return sum(status == RIGHT for status in self.statuses.values())

    @property
    def all_right(self) -> bool:
        return self.right == len(self.statuses)

    def __str__(self) -> str:
        lines = [f"{self.title}: {self.right} of {len(self.statuses)} right"]
        for number, status in self.statuses.items():
            lines.append(f"  {number}. {status}: {self.messages[number]}")
        return "\n".join(lines)

    def markdown(self) -> str:
        lines = [f"**{self.title}: {self.right} of {len(self.statuses)} right**", ""]
        for number, status in self.statuses.items():
            lines.append(f"{number}. **{status}.** {self.messages[number]}")
        return "\n".join(lines)

    def _repr_markdown_(self) -> str:
        return self.markdown()


def _show(result: QuizResult) -> None:
    """As Markdown (the maths typeset) in a notebook, as text elsewhere."""
    try:
        from IPython import get_ipython

        shell = get_ipython()
    except ImportError:
        shell = None
    if shell is not None and getattr(shell, "kernel", None) is not None:
        from IPython.display import Markdown, display

        display(Markdown(result.markdown()))
    else:
        print(result, flush=True)


def _in_kernel() -> bool:
    """Running in a Jupyter kernel (where widgets can be drawn)."""
    try:
        from IPython import get_ipython

        shell = get_ipython()
    except ImportError:
        return False
    return shell is not None and getattr(shell, "kernel", None) is not None


def _plain(markdown: str) -> str:
    """A choice's Markdown as a tooltip's plain text: no backticks, stars or dollar signs."""
    return " ".join(markdown.replace("`", "").replace("**", "").replace("$", "").split())


def _buttons_note(title: str) -> dict:
    """The output metadata that puts a note where the buttons were once their kernel is gone."""
    from rlcourse.saved_outputs import note_metadata

    text = (f"{title}: buttons to answer by clicking were here while the kernel that drew them ran; "
            "run this cell to show them again (or write your answers in the cell below).")
    return note_metadata({"text/plain": text, "text/html": f"<p><i>{text}</i></p>"}, on_site=False)


@dataclass(frozen=True)
class Quiz:
    """A few numbered questions (numbered from 1) that :meth:`grade` marks right or wrong."""

    title: str
    questions: tuple[Question, ...] = field(default_factory=tuple)

    def __post_init__(self):
        if not self.questions:
            raise ValueError("a quiz needs at least one question")

    def markdown(self) -> str:
        """The questions as Markdown, numbered, with their choices."""
        parts = [f"**{self.title}**"]
        for number, question in enumerate(self.questions, start=1):
            parts.append(f"{number}. {question.text}" + ("" if question.choices else " *(a number)*"))
            for letter, choice in (question.choices or {}).items():
                parts.append(f"    - **({letter})** {choice}")
        return "\n".join(parts)

    def _repr_markdown_(self) -> str:
        return self.markdown()

    def __str__(self) -> str:
        return self.markdown()

    def _ipython_display_(self) -> None:
        """In a notebook: the questions (Markdown, the maths typeset), then :meth:`buttons` under them."""
        from IPython.display import Markdown, display

        display(Markdown(self.markdown()))
        panel = self.buttons() if _in_kernel() else None
        if panel is not None:
            display(panel, metadata=_buttons_note(self.title))

    def buttons(self):
        """The quiz as widgets: per question, a button per choice (or a box for a number and a Check button);
        a click shows "right" and the explanation, or "not yet" and the hint, from :meth:`Question.judge`, and
        the line at the bottom counts the questions answered right. None where ipywidgets is not installed."""
        try:
            import ipywidgets as widgets
        except ImportError:
            return None
        from IPython.display import Markdown

        statuses = {number: UNANSWERED for number in range(1, len(self.questions) + 1)}
        score = widgets.HTML(self._score_line(statuses))
        rows = []
        for number, question in enumerate(self.questions, start=1):
            verdict = widgets.Output()

            def mark(given, *, number=number, question=question, verdict=verdict, pressed=None, group=()):
                status, message = question.judge(given)
                statuses[number] = status
                for button in group:
                    button.button_style = ""
                if pressed is not None:
                    pressed.button_style = "success" if status == RIGHT else "warning"
                verdict.clear_output()
                with verdict:
                    from IPython.display import display

                    display(Markdown(f"**{status}.** {message}"))
                score.value = self._score_line(statuses)

            label = widgets.HTML(f"<b>{number}.</b>", layout=widgets.Layout(width="2.5em"))
            if question.choices is not None:
                group = [widgets.Button(description=f"({letter})", tooltip=_plain(text),
                                        layout=widgets.Layout(width="auto", min_width="3.5em"))
                         for letter, text in question.choices.items()]
                for button, letter in zip(group, question.choices):
                    button.on_click(lambda button, letter=letter, mark=mark, group=group:
                                    mark(letter, pressed=button, group=group))
                controls = [label, *group]
            else:
                box = widgets.Text(placeholder="a number", layout=widgets.Layout(width="9em"))
                check = widgets.Button(description="Check", layout=widgets.Layout(width="auto"))

                def check_number(_button=None, *, box=box, mark=mark, check=check):
                    text = box.value.strip()
                    try:
                        given = float(text) if text else None
                    except ValueError:
                        given = text
                    mark(given, pressed=check, group=[check])

                check.on_click(check_number)
                controls = [label, box, check]
            rows.append(widgets.VBox([widgets.HBox(controls), verdict]))
        return widgets.VBox([widgets.HTML("<i>Answer by clicking</i> (or write your answers in the cell "
                                          "below and run it):"), *rows, score],
                            layout=widgets.Layout(margin="0.4em 0 0.6em 0"))

    def _score_line(self, statuses: Mapping[int, str]) -> str:
        right = sum(status == RIGHT for status in statuses.values())
        return f"<b>{self.title}: {right} of {len(statuses)} right</b>"

    def grade(self, answers: Mapping[int, object] | Callable[[], Mapping[int, object]], *,
              show: bool = True) -> QuizResult:
        """Mark ``answers`` ({question number: letter or number}, or a function returning that).

        A function that still raises ``NotImplementedError`` (the stub) counts as nothing
        answered. Shows one line per question (Markdown in a notebook) unless ``show`` is False.

        Raises:
            TypeError: ``answers`` is not a dict (or a function returning one).
            KeyError: an answer is given for a question that does not exist.
        """
        if callable(answers):
            try:
                answers = answers()
            except NotImplementedError:
                answers = {}
        if answers is None:
            answers = {}
        if not isinstance(answers, Mapping):
            raise TypeError(f"answers must be a dict {{question number: answer}}, like {{1: 'b', 2: 0.5}}; "
                            f"got {type(answers).__name__}")
        numbers = range(1, len(self.questions) + 1)
        given = {}
        for key, value in answers.items():
            try:
                number = int(key)
            except (TypeError, ValueError):
                number = None
            if number not in numbers or isinstance(key, bool):
                raise KeyError(f"there is no question {key!r} in {self.title!r}: the questions are numbered "
                               f"1 to {len(self.questions)}")
            given[number] = value
        statuses, messages = {}, {}
        for number, question in zip(numbers, self.questions):
            statuses[number], messages[number] = question.judge(given.get(number))
        result = QuizResult(self.title, statuses, messages)
        if show:
            _show(result)
        return result
