"""Exercises that run before they are solved, and checks that say exactly what differs.

In a lesson, an exercise is a function whose body the learner writes::

    @rlcourse.exercise("0.1", reference=rlcourse.algos.returns.discounted_return)
    def discounted_return(rewards: np.ndarray, gamma: float) -> float:
        \"\"\"...\"\"\"
        # BEGIN SOLUTION
        ...
        # END SOLUTION

followed by a check cell::

    rlcourse.check(discounted_return, [dict(rewards=np.ones(3), gamma=0.5), ...])

The generator (``python -m rlcourse.build_notebooks``) replaces each solution region with a
stub that raises ``NotImplementedError``. Calling an unfinished exercise then runs the reference
instead and says so once, so the whole lesson runs before any exercise is done.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np


def exercise(number: str, *, reference: Callable) -> Callable[[Callable], Callable]:
    """Mark a function as exercise ``number`` with its ``reference`` implementation.

    The decorated function behaves like the learner's function; while its body is still the
    stub (it raises ``NotImplementedError``), it calls ``reference``
    instead and prints one line saying so.
    """

    def decorate(function: Callable) -> Callable:
        noted = False

        @functools.wraps(function)
        def run(*args, **kwargs):
            nonlocal noted
            try:
                return function(*args, **kwargs)
            except NotImplementedError:
                if not noted:
                    sys.stderr.flush()  # what was printed before the note shows before it
                    print(f"Exercise {number} `{function.__name__}` is not done yet: "
                          "using the reference so the lesson runs on", flush=True)
                    noted = True
                return reference(*args, **kwargs)

        run.exercise_number = number
        run.reference = reference
        run.learner_function = function
        return run

    return decorate


@dataclass
class CheckResult:
    """The outcome of checking an exercise: ``status`` is "passed", "not done" or "failed"."""

    number: str
    name: str
    status: str
    message: str

    @property
    def passed(self) -> bool:
        return self.status == "passed"


def check_against_reference(function: Callable, reference: Callable, cases: Iterable,
                            *, number: str = "?", rtol: float = 1e-5, atol: float = 1e-6) -> CheckResult:
    """Call ``function`` and ``reference`` on each case and compare their outputs.

    Args:
        function: the learner's function (an undecorated one, or the decorated exercise).
        reference: the reference implementation.
        cases: each a dict of keyword arguments, or a tuple of positional arguments. Every call
            gets its own deep copy of the inputs, so a function that changes its inputs cannot
            spoil the comparison.
        rtol, atol: tolerances for numbers, arrays and tensors (``np.allclose``).
    """
    learner = getattr(function, "learner_function", function)
    name = getattr(learner, "__name__", "function")
    cases = list(cases)
    if not cases:
        raise ValueError("check needs at least one case")
    for index, case in enumerate(cases, start=1):
        args, kwargs = (case if isinstance(case, tuple) else ()), (case if isinstance(case, Mapping) else {})
        expected = reference(*copy.deepcopy(args), **copy.deepcopy(kwargs))
        try:
            got = learner(*copy.deepcopy(args), **copy.deepcopy(kwargs))
        except NotImplementedError:
            return CheckResult(number, name, "not done",
                               f"Exercise {number} `{name}`: not done yet (write the body where it says YOUR CODE HERE).")
        except Exception as error:
            return CheckResult(number, name, "failed",
                               f"Exercise {number} `{name}`: case {index} ({_describe_inputs(args, kwargs)}) "
                               f"raised {type(error).__name__}: {error}")
        difference = _difference(expected, got, rtol, atol)
        if difference is not None:
            return CheckResult(number, name, "failed",
                               f"Exercise {number} `{name}`: case {index} differs.\n"
                               f"  inputs:   {_describe_inputs(args, kwargs)}\n"
                               f"  expected: {_short(expected)}\n"
                               f"  got:      {_short(got)}\n"
                               f"  ({difference})")
    return CheckResult(number, name, "passed", f"Exercise {number} `{name}`: passed ({len(cases)} cases).")


def check(function: Callable, cases: Iterable, **tolerances) -> CheckResult:
    """Check an exercise made with :func:`exercise` against its reference and print the outcome."""
    reference = getattr(function, "reference", None)
    if reference is None:
        raise TypeError(f"{getattr(function, '__name__', function)!r} is not an exercise: "
                        "decorate it with @rlcourse.exercise(number, reference=...).")
    result = check_against_reference(function, reference, cases, number=function.exercise_number, **tolerances)
    print(result.message)
    return result


def _to_numpy(value):
    if hasattr(value, "detach"):
        return value.detach().cpu().numpy()
    return value


def _difference(expected, got, rtol: float, atol: float) -> str | None:
    """None when ``got`` matches ``expected``; otherwise a short reason."""
    expected, got = _to_numpy(expected), _to_numpy(got)
    if dataclasses.is_dataclass(expected) and not isinstance(expected, type):
        if type(got) is not type(expected):
            return f"expected a {type(expected).__name__}, got {type(got).__name__}"
        for field in dataclasses.fields(expected):
            reason = _difference(getattr(expected, field.name), getattr(got, field.name), rtol, atol)
            if reason:
                return f"field {field.name!r}: {reason}"
        return None
    if isinstance(expected, Mapping):
        if not isinstance(got, Mapping) or set(got) != set(expected):
            return f"expected a dict with keys {sorted(expected)}, got {type(got).__name__}"
        for key in expected:
            reason = _difference(expected[key], got[key], rtol, atol)
            if reason:
                return f"key {key!r}: {reason}"
        return None
    if isinstance(expected, (tuple, list)) and not _is_numeric_sequence(expected):
        if not isinstance(got, (tuple, list)) or len(got) != len(expected):
            return f"expected a sequence of {len(expected)} items, got {type(got).__name__}"
        for i, (e, g) in enumerate(zip(expected, got)):
            reason = _difference(e, g, rtol, atol)
            if reason:
                return f"item {i}: {reason}"
        return None
    if isinstance(expected, (np.ndarray, int, float, np.number, list, tuple)) and not isinstance(expected, bool):
        try:
            e = np.asarray(expected, dtype=float)
            g = np.asarray(got, dtype=float)
        except (TypeError, ValueError):
            return f"expected numbers, got {type(got).__name__}"
        if e.shape != g.shape:
            return f"shape {g.shape} instead of {e.shape}"
        if not np.allclose(e, g, rtol=rtol, atol=atol, equal_nan=True):
            worst = int(np.argmax(np.abs(e - g))) if e.size else 0
            return f"largest difference {np.max(np.abs(e - g)):.3g} at flat index {worst}"
        return None
    return None if expected == got else "values differ"


def _is_numeric_sequence(value) -> bool:
    return all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value)


def _short(value, limit: int = 160) -> str:
    value = _to_numpy(value)
    if isinstance(value, np.ndarray):
        with np.printoptions(precision=4, threshold=12, edgeitems=3):
            text = f"array{value.shape} {value}" if value.ndim else repr(value.item())
    else:
        text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _describe_inputs(args: tuple, kwargs: Mapping) -> str:
    parts = [_short(a, 60) for a in args] + [f"{k}={_short(v, 60)}" for k, v in kwargs.items()]
    return ", ".join(parts)
