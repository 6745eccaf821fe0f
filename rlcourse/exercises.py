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

A check compares values, and for functions of tensors (losses, targets) also gradients: the
learner's function is called again with inputs that require gradients, and must pass gradients
to each input and each module's weights as the reference does. So a loss with the right value
whose gradient was cut (``.item()``, numpy, ``.detach()``) fails, and so does a target that should
be a constant but carries a gradient. In JupyterLab a check prints; under the tests
(``RLCOURSE_STRICT_CHECKS``) a failed one raises.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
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


STRICT_VARIABLE = "RLCOURSE_STRICT_CHECKS"
"""Unset (JupyterLab): a check only prints. ``failed``: a failed check raises (the tests of notebooks/);
``all``: a check not done raises too (the tests of solutions/)."""


class ExerciseCheckError(AssertionError):
    """A check failed where ``RLCOURSE_STRICT_CHECKS`` asks checks to raise (under the tests)."""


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
        problem = _gradient_difference(learner, reference, args, kwargs)
        if problem is not None:
            return CheckResult(number, name, "failed",
                               f"Exercise {number} `{name}`: case {index} has the right value, but {problem}\n"
                               f"  inputs:   {_describe_inputs(args, kwargs)}")
    return CheckResult(number, name, "passed", f"Exercise {number} `{name}`: passed ({len(cases)} cases).")


# ---- gradients: a loss must be the same function, not only the same number -------------------
def _gradient_difference(learner: Callable, reference: Callable, args: tuple, kwargs: Mapping) -> str | None:
    """None when ``learner`` passes gradients to the case's tensors and modules as ``reference`` does.

    Both are called again on copies of the inputs whose floating-point tensors require gradients
    (as they do in training); then the gradients of a fixed random weighting of each output are
    compared, input by input. Functions of arrays, or that cannot take such inputs, are skipped.
    """
    try:
        import torch
    except ImportError:
        return None
    if not any(_differentiable(v, torch) for v in (*args, *kwargs.values())):
        return None
    ref_args, ref_kwargs, ref_leaves = _with_gradients(args, kwargs, torch)
    try:
        ref_out = reference(*ref_args, **ref_kwargs)
    except Exception:
        return None  # not a function of differentiable inputs: its values were checked above
    learner_args, learner_kwargs, learner_leaves = _with_gradients(args, kwargs, torch)
    ref_tensors = _output_tensors(ref_out, torch)
    try:
        learner_out = learner(*learner_args, **learner_kwargs)
    except Exception as error:
        if any(t.requires_grad for t in ref_tensors):
            return (f"it raised {type(error).__name__}: {error} when its inputs require gradients, as they do in "
                    "training. Use torch operations on them (no .numpy(), .item() or numpy functions).")
        return None
    learner_tensors = _output_tensors(learner_out, torch)
    if not any(t.requires_grad for t in ref_tensors):
        if any(t.requires_grad for t in learner_tensors):
            return ("it carries a gradient where the reference's result is a constant: compute it under "
                    "torch.no_grad() or .detach() it (a target must not be trained towards itself).")
        return None
    if not any(t.requires_grad for t in learner_tensors):
        return ("it carries no gradient, so training would not change anything: a .item(), .detach(), "
                "torch.no_grad() or a round trip through numpy cut it. Compute it with torch operations.")
    if len(learner_tensors) != len(ref_tensors):
        return None  # the value check above already compared the structure
    ref_grads = _weighted_gradients(ref_tensors, ref_leaves, torch)
    learner_grads = _weighted_gradients(learner_tensors, learner_leaves, torch)
    for (name, expected), got in zip(ref_grads.items(), learner_grads.values()):
        if torch.allclose(expected, got, rtol=1e-4, atol=1e-5):
            continue
        if not expected.any():
            return (f"the gradient reaches {name}, where the reference's does not: that part must be a constant "
                    "here (.detach() it).")
        if not got.any():
            return (f"no gradient reaches {name}: something cut it (.detach(), torch.no_grad(), .item() or numpy).")
        worst = float((expected - got).abs().max())
        return (f"its gradient with respect to {name} differs (largest difference {worst:.3g}): the value matches at "
                "these inputs, but it is not the same function around them.")
    return None


def _differentiable(value, torch) -> bool:
    return isinstance(value, torch.nn.Module) or (isinstance(value, torch.Tensor) and value.is_floating_point())


def _with_gradients(args: tuple, kwargs: Mapping, torch):
    """Copies of the inputs, floating tensors requiring gradients, and {name: leaf tensor} to differentiate by."""
    leaves: dict[str, object] = {}

    def prepare(value, name: str):
        value = copy.deepcopy(value)
        if isinstance(value, torch.nn.Module):
            for parameter_name, parameter in value.named_parameters():
                if parameter.requires_grad:
                    leaves[f"`{name}.{parameter_name}`"] = parameter
            return value
        if isinstance(value, torch.Tensor) and value.is_floating_point():
            leaf = value.detach().clone().requires_grad_(True)
            leaves[f"`{name}`"] = leaf
            return leaf * 1.0  # not a leaf: a function may change it in place, as it may its plain input
        return value

    new_args = tuple(prepare(v, f"argument {i + 1}") for i, v in enumerate(args))
    new_kwargs = {k: prepare(v, k) for k, v in kwargs.items()}
    return new_args, new_kwargs, leaves


def _output_tensors(value, torch) -> list:
    if isinstance(value, torch.Tensor):
        return [value] if value.is_floating_point() else []
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = [getattr(value, f.name) for f in dataclasses.fields(value)]
    if isinstance(value, Mapping):
        value = list(value.values())
    if isinstance(value, (tuple, list)):
        return [t for item in value for t in _output_tensors(item, torch)]
    return []


def _weighted_gradients(outputs: list, leaves: dict, torch) -> dict:
    """{leaf name: d(sum_k w_k . output_k)/d leaf} with fixed random weights w_k (zeros where unused)."""
    generator = torch.Generator().manual_seed(0)
    total = sum((out * torch.randn(out.shape, generator=generator, dtype=out.dtype)).sum()
                for out in outputs if out.requires_grad)
    names, tensors = list(leaves), list(leaves.values())
    grads = torch.autograd.grad(total, tensors, allow_unused=True)
    return {name: (g if g is not None else torch.zeros_like(t)).detach()
            for name, t, g in zip(names, tensors, grads)}


def check(function: Callable, cases: Iterable, **tolerances) -> CheckResult:
    """Check an exercise made with :func:`exercise` against its reference and print the outcome."""
    reference = getattr(function, "reference", None)
    if reference is None:
        raise TypeError(f"{getattr(function, '__name__', function)!r} is not an exercise: "
                        "decorate it with @rlcourse.exercise(number, reference=...).")
    result = check_against_reference(function, reference, cases, number=function.exercise_number, **tolerances)
    print(result.message)
    strictness = os.environ.get(STRICT_VARIABLE, "").strip().lower()
    if (result.status == "failed" and strictness in ("failed", "all")) or (result.status == "not done" and strictness == "all"):
        raise ExerciseCheckError(result.message)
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
