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
import inspect
import os
import sys
import types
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
                result = function(*args, **kwargs)
            except NotImplementedError:
                run.reference_calls += 1
                if not noted:
                    sys.stderr.flush()  # what was printed before the note shows before it
                    print(f"Exercise {number} `{function.__name__}` is not done yet: "
                          "using the reference so the lesson runs on", flush=True)
                    noted = True
                return reference(*args, **kwargs)
            run.learner_calls += 1
            return result

        run.learner_calls = 0  # calls the learner's code answered, in this kernel so far
        run.reference_calls = 0  # calls that fell back to the reference (the stub raised NotImplementedError)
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


def check_against_reference(function: Callable, reference: Callable, cases: Iterable, *, number: str = "?",
                            calls: int = 1, draws: int | None = None, constants: Iterable[str] = (),
                            rtol: float = 1e-5, atol: float = 1e-6) -> CheckResult:
    """Call ``function`` and ``reference`` on each case and compare what they return and what they change.

    Args:
        function: the learner's function (an undecorated one, or the decorated exercise).
        reference: the reference implementation.
        cases: each a dict of keyword arguments, or a tuple of positional arguments. The learner
            and the reference each get their own deep copy of a case (objects shared inside a case
            stay shared in its copy), so a function that changes its inputs cannot spoil the
            comparison. After the calls, the inputs' states are compared too (weights, optimiser
            state, arrays, fields): an update is checked by its effect, and a function that must
            not change its inputs fails if it does. Random generators are not compared.
        calls: call the function this many times on the same copied inputs (an update step k
            times); the last return value and the inputs afterwards are compared.
        draws: a sampler: call it this many times on the same copied inputs (its generator
            advances) and compare the distribution of its outputs, position by position
            (frequencies of integer outputs; mean and spread of real ones), not the samples
            themselves, so any correct sampler passes.
        constants: names of tensor inputs that are constants in training (a 0/1 mask such as
            ``terminated``, a target computed without gradient): the gradient check does not
            differentiate by them, so a correct answer that treats them as constants passes.
        rtol, atol: tolerances for numbers, arrays and tensors (``np.allclose``).
    """
    learner = getattr(function, "learner_function", function)
    name = getattr(learner, "__name__", "function")
    cases = list(cases)
    if not cases:
        raise ValueError("check needs at least one case")
    if calls < 1 or (draws is not None and draws < 2):
        raise ValueError(f"calls must be at least 1 and draws at least 2, got calls={calls}, draws={draws}")
    repeats = draws or calls
    for index, case in enumerate(cases, start=1):
        args, kwargs = (case if isinstance(case, tuple) else ()), (case if isinstance(case, Mapping) else {})
        shown = _describe_inputs(args, kwargs)
        ref_args, ref_kwargs = copy.deepcopy((args, kwargs))
        expected = [reference(*ref_args, **ref_kwargs) for _ in range(repeats)]
        learner_args, learner_kwargs = copy.deepcopy((args, kwargs))
        try:
            got = [learner(*learner_args, **learner_kwargs) for _ in range(repeats)]
        except NotImplementedError:
            return CheckResult(number, name, "not done",
                               f"Exercise {number} `{name}`: not done yet (write the body where it says YOUR CODE HERE).")
        except Exception as error:
            return CheckResult(number, name, "failed",
                               f"Exercise {number} `{name}`: case {index} ({shown}) "
                               f"raised {type(error).__name__}: {error}")
        after = "" if repeats == 1 else f" after {repeats} calls"
        # what an update changed says more than the numbers it returns, so the inputs' states come first
        changed = _input_state_difference((ref_args, ref_kwargs), (learner_args, learner_kwargs), rtol, atol)
        if changed is not None:
            return CheckResult(number, name, "failed",
                               f"Exercise {number} `{name}`: case {index}: {'after the call' if repeats == 1 else after[1:]}"
                               f", {_returned_first(expected, got, draws, rtol, atol)} "
                               f"{_changed_argument(changed, reference, len(args))}.\n"
                               f"  inputs:   {shown}\n  ({changed})")
        if draws:
            difference = _distribution_difference(expected, got) or _joint_difference(expected, got)
            if difference is not None:
                return CheckResult(number, name, "failed",
                                   f"Exercise {number} `{name}`: case {index}: over {draws} draws its samples do not "
                                   f"follow the reference's distribution.\n  inputs:   {shown}\n  ({difference})")
            if _ignores_its_generator(learner, reference, args, kwargs):
                return CheckResult(number, name, "failed",
                                   f"Exercise {number} `{name}`: case {index}: its samples do not come from the "
                                   "generator it is given: called twice with generators in the same state, it drew "
                                   "different samples (the global random state differed between the calls). Pass "
                                   "the generator to every random call (generator=..., or the Generator's own "
                                   f"methods), so that a seeded run repeats.\n  inputs:   {shown}")
        else:
            difference = _difference(expected[-1], got[-1], rtol, atol)
            if difference is not None:
                return CheckResult(number, name, "failed",
                                   f"Exercise {number} `{name}`: case {index} differs{after}.\n"
                                   f"  inputs:   {shown}\n"
                                   f"  expected: {_short(expected[-1])}\n"
                                   f"  got:      {_short(got[-1])}\n"
                                   f"  ({difference})")
        if repeats == 1:
            problem = _gradient_difference(learner, reference, args, kwargs, frozenset(constants))
            if problem is not None:
                return CheckResult(number, name, "failed",
                                   f"Exercise {number} `{name}`: case {index} has the right value, but {problem}\n"
                                   f"  inputs:   {shown}")
    return CheckResult(number, name, "passed", f"Exercise {number} `{name}`: passed ({len(cases)} cases).")


# ---- what a function changed: the inputs' states after the calls ------------------------------
def _returned_first(expected: list, got: list, draws: int | None, rtol: float, atol: float) -> str:
    """What a learner sees first, for a message about an input's state: whether the returns matched."""
    if draws:
        return "whatever it drew,"
    try:
        difference = _difference(expected[-1], got[-1], rtol, atol)
    except Exception:  # only words for the message: the verdict is the inputs' difference
        difference = "values differ"
    if difference is None:
        return "it returns what the reference returns, but"
    return (f"it returns something else ({difference}; expected {_short(expected[-1], 80)}, "
            f"got {_short(got[-1], 80)}), and")


def _changed_argument(changed: str, reference: Callable, positional: int) -> str:
    """The argument a state difference is about, in words: "`q_network` is not as the reference leaves it"."""
    label = changed[1:].split(" ", 1)[0].split("`", 1)[0] if changed.startswith("`") else ""
    if changed.startswith("`argument "):
        position = changed[len("`argument "):].split("`", 1)[0].split(" ", 1)[0]
        try:
            names = [p.name for p in inspect.signature(reference).parameters.values()][:positional]
            label = f"argument {position} ({names[int(position) - 1]})"
        except (TypeError, ValueError, IndexError):
            label = f"argument {position}"
        return f"its {label} is not as the reference leaves it"
    return f"`{label}` is not as the reference leaves it" if label else "its inputs are not as the reference leaves them"


def _input_state_difference(reference_inputs: tuple, learner_inputs: tuple, rtol: float, atol: float) -> str | None:
    """None when every input ended in the same state for the learner as for the reference."""
    (ref_args, ref_kwargs), (learner_args, learner_kwargs) = reference_inputs, learner_inputs
    named = [(f"argument {i + 1}", r, g) for i, (r, g) in enumerate(zip(ref_args, learner_args))]
    named += [(key, ref_kwargs[key], learner_kwargs[key]) for key in ref_kwargs]
    for label, ref_value, learner_value in named:
        reason = _state_walk(_state(ref_value), _state(learner_value), f"`{label}", rtol, atol)
        if reason is not None:
            return reason
    return None


class _Parts(dict):
    """The parts of an input's state, keyed by how each is written after its owner (".actor", "[2]")."""


def _state_walk(expected, got, path: str, rtol: float, atol: float) -> str | None:
    if isinstance(expected, _Parts) and isinstance(got, _Parts):
        for key in [*expected, *(k for k in got if k not in expected)]:
            if key not in got or key not in expected:
                return f"{path}{key}` is {'missing' if key not in got else 'extra'} afterwards"
            if key == " length" and expected[key] != got[key]:
                return f"{path}` holds {got[key]} items afterwards, the reference's {expected[key]}"
            reason = _state_walk(expected[key], got[key], path + key, rtol, atol)
            if reason is not None:
                return reason
        return None
    reason = _difference(expected, got, rtol, atol)
    return None if reason is None else f"{path}` afterwards: {reason}"


def _state(value, seen: frozenset = frozenset()):
    """What a function can change of ``value``, as nested :class:`_Parts` with arrays at the leaves (generators left out)."""
    import torch

    if id(value) in seen:
        return "(seen above)"
    seen = seen | {id(value)}
    if isinstance(value, (torch.Generator, np.random.Generator, np.random.RandomState, types.FunctionType,
                          types.MethodType, types.BuiltinFunctionType, functools.partial, type)):
        return None
    if isinstance(value, (torch.Tensor, np.ndarray, str, bytes, int, float, complex, bool, type(None), np.number)):
        return value
    if isinstance(value, torch.nn.Module):
        return _Parts({f" parameter {k}": v for k, v in value.state_dict().items()})
    if isinstance(value, torch.optim.Optimizer):
        parts = _Parts({f" parameter {i} state": _state(value.state[p], seen) for i, p in
                        enumerate(p for group in value.param_groups for p in group["params"]) if p in value.state})
        parts.update({f" group {i} {k}": v for i, group in enumerate(value.param_groups)
                      for k, v in group.items() if k != "params"})
        return parts
    if isinstance(value, Mapping):
        return _Parts({f"[{k!r}]": _state(v, seen) for k, v in value.items()})
    if hasattr(value, "_fields"):
        return _Parts({f".{f}": _state(getattr(value, f), seen) for f in value._fields})
    if isinstance(value, (list, tuple)):
        return _Parts({" length": len(value)} | {f"[{i}]": _state(v, seen) for i, v in enumerate(value)})
    if dataclasses.is_dataclass(value):
        return _Parts({f".{f.name}": _state(getattr(value, f.name), seen) for f in dataclasses.fields(value)})
    attributes = getattr(value, "__dict__", None)
    if attributes is not None:
        return _Parts({f".{k}": _state(v, seen) for k, v in attributes.items()})
    return None


# ---- samplers: the same distribution, not the same samples ----------------------------------
def _distribution_difference(expected: list, got: list) -> str | None:
    """None when the draws in ``got`` follow the distribution of those in ``expected``, position by position."""
    reference_draws = np.stack([np.asarray(_to_numpy(e)) for e in expected])
    try:
        learner_draws = np.stack([np.asarray(_to_numpy(g)) for g in got])
    except (TypeError, ValueError):
        return "its outputs are not arrays of one shape"
    if _kind(expected[0]) != _kind(got[0]):
        return f"expected a {_kind(expected[0])}, got {_kind(got[0])}"
    if reference_draws.shape != learner_draws.shape:
        return f"shape {learner_draws.shape[1:]} instead of {reference_draws.shape[1:]}"
    draws = len(reference_draws)
    ref_flat = reference_draws.reshape(draws, -1)
    learner_flat = learner_draws.reshape(draws, -1)
    shape = reference_draws.shape[1:]
    if np.issubdtype(reference_draws.dtype, np.integer) or reference_draws.dtype == bool:
        for value in np.union1d(ref_flat, learner_flat):
            p_ref, p_got = (ref_flat == value).mean(axis=0), (learner_flat == value).mean(axis=0)
            pooled = (p_ref + p_got) / 2
            limit = 5 * np.sqrt(2 * pooled * (1 - pooled) / draws) + 2 / draws
            bad = np.abs(p_ref - p_got) > limit
            if bad.any():
                position = int(np.argmax(bad))
                return (f"value {value} comes {p_got[position]:.1%} of the time {_position(position, shape)}, "
                        f"the reference's {p_ref[position]:.1%}")
        return None
    mean_ref, mean_got = ref_flat.mean(axis=0), learner_flat.mean(axis=0)
    std_ref, std_got = ref_flat.std(axis=0), learner_flat.std(axis=0)
    mean_bad = np.abs(mean_ref - mean_got) > 5 * np.sqrt((std_ref**2 + std_got**2) / draws) + 1e-9
    std_bad = np.abs(std_ref - std_got) > 5 * np.sqrt((std_ref**2 + std_got**2) / (2 * draws)) + 1e-9
    for bad, what, ref_stat, got_stat in ((mean_bad, "mean", mean_ref, mean_got), (std_bad, "spread", std_ref, std_got)):
        if bad.any():
            position = int(np.argmax(bad))
            return (f"the {what} of its samples {_position(position, shape)} is {got_stat[position]:.4g}, "
                    f"the reference's {ref_stat[position]:.4g}")
    return None


def _joint_difference(expected: list, got: list) -> str | None:
    """None when integer draws at two positions come together as often as the reference's do (a batch of
    independent draws, not one coin for all rows); checked for the first position against the second and the last."""
    reference_draws = np.stack([np.asarray(_to_numpy(e)) for e in expected]).reshape(len(expected), -1)
    learner_draws = np.stack([np.asarray(_to_numpy(g)) for g in got]).reshape(len(got), -1)
    if not (np.issubdtype(reference_draws.dtype, np.integer) or reference_draws.dtype == bool):
        return None
    draws, size = reference_draws.shape
    shape = np.asarray(_to_numpy(expected[0])).shape
    for other in sorted({1, size - 1} - {0}) if size > 1 else []:
        ref_pairs = _pair_frequencies(reference_draws[:, 0], reference_draws[:, other])
        got_pairs = _pair_frequencies(learner_draws[:, 0], learner_draws[:, other])
        for pair in ref_pairs.keys() | got_pairs.keys():
            p_ref, p_got = ref_pairs.get(pair, 0.0), got_pairs.get(pair, 0.0)
            pooled = (p_ref + p_got) / 2
            if abs(p_ref - p_got) > 5 * np.sqrt(2 * pooled * (1 - pooled) / draws) + 2 / draws:
                return (f"the values {pair[0]} {_position(0, shape)} and {pair[1]} {_position(other, shape)} come "
                        f"together {p_got:.1%} of the time, the reference's {p_ref:.1%}: each row's draws must be "
                        "independent of the others' (one random number per row, not one for the whole batch)")
    return None


def _pair_frequencies(first: np.ndarray, second: np.ndarray) -> dict[tuple, float]:
    pairs, counts = np.unique(np.stack([first, second], axis=1), axis=0, return_counts=True)
    return {(a.item(), b.item()): count / len(first) for (a, b), count in zip(pairs, counts)}


def _ignores_its_generator(learner: Callable, reference: Callable, args: tuple, kwargs: Mapping) -> bool:
    """True when a case passes a random generator, the reference's draw depends only on it, and the learner's does
    not: two calls on copies of the case (generators in the same state) under different global random states."""
    import random

    try:
        import torch
    except ImportError:
        torch = None
    values = (*args, *kwargs.values())
    if not any(isinstance(v, np.random.Generator) or (torch is not None and isinstance(v, torch.Generator))
               for v in values):
        return False
    saved = (random.getstate(), np.random.get_state(), torch.get_rng_state() if torch is not None else None)

    def draw_twice(function: Callable) -> tuple:
        outputs = []
        for global_seed in (12345, 54321):
            random.seed(global_seed)
            np.random.seed(global_seed)
            if torch is not None:
                torch.manual_seed(global_seed)
            call_args, call_kwargs = copy.deepcopy((args, kwargs))
            outputs.append(function(*call_args, **call_kwargs))
        return tuple(outputs)

    try:
        reference_draws = draw_twice(reference)
        if _difference(reference_draws[0], reference_draws[1], 0.0, 0.0) is not None:
            return False  # the reference itself draws from the global state here: nothing to hold the learner to
        learner_draws = draw_twice(learner)
        return _difference(learner_draws[0], learner_draws[1], 0.0, 0.0) is not None
    finally:
        random.setstate(saved[0])
        np.random.set_state(saved[1])
        if torch is not None:
            torch.set_rng_state(saved[2])


def _position(flat_index: int, shape: tuple) -> str:
    """'at position (1, 2)' for a flat index into an array of ``shape`` ('at index 3' in 1-D)."""
    if len(shape) == 0:
        return "(a single value)"
    index = np.unravel_index(flat_index, shape)
    return f"at index {index[0]}" if len(shape) == 1 else f"at position {tuple(int(i) for i in index)}"


# ---- gradients: a loss must be the same function, not only the same number -------------------
def _gradient_difference(learner: Callable, reference: Callable, args: tuple, kwargs: Mapping,
                         constants: frozenset = frozenset()) -> str | None:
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
    ref_args, ref_kwargs, ref_leaves = _with_gradients(args, kwargs, torch, constants)
    try:
        ref_out = reference(*ref_args, **ref_kwargs)
    except Exception:
        return None  # not a function of differentiable inputs: its values were checked above
    learner_args, learner_kwargs, learner_leaves = _with_gradients(args, kwargs, torch, constants)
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


def _with_gradients(args: tuple, kwargs: Mapping, torch, constants: frozenset = frozenset()):
    """Copies of the inputs, floating tensors requiring gradients (but ``constants``), and {name: leaf} to differentiate by."""
    leaves: dict[str, object] = {}

    def prepare(value, name: str):
        value = copy.deepcopy(value)
        if name in constants:
            return value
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
    return _report(check_against_reference(function, reference, cases, number=function.exercise_number, **tolerances))


def _report(result: CheckResult) -> CheckResult:
    """Print a check's outcome; raise where ``RLCOURSE_STRICT_CHECKS`` asks (under the tests)."""
    print(result.message)
    strictness = os.environ.get(STRICT_VARIABLE, "").strip().lower()
    if (result.status == "failed" and strictness in ("failed", "all")) or (result.status == "not done" and strictness == "all"):
        raise ExerciseCheckError(result.message)
    return result


def check_fix(function: Callable, cases: Iterable, *, planted: Callable, **tolerances) -> CheckResult:
    """Check a find-the-bug exercise: the learner's edit of shipped code that has a planted bug in it, and print it.

    The exercise is made with :func:`exercise` as any other (its ``reference`` is the code without the bug); the
    learner's notebook holds the code with the bug (``# BEGIN FIX`` in the solution, see
    :mod:`rlcourse.build_notebooks`). The outcome is "passed" when the function now behaves as the reference on
    every case (values, what it changes, gradients: :func:`check_against_reference`), "not done" while it still
    behaves as ``planted`` (the shipped code with the bug) on every case, and "failed" when it behaves as neither.

    Args:
        function: the exercise (decorated with :func:`exercise`).
        cases: as for :func:`check_against_reference`; they must tell the planted code from the reference.
        planted: the shipped code with its bug, as a function of the same signature.
        tolerances: ``calls``, ``draws``, ``constants``, ``rtol``, ``atol`` as for :func:`check_against_reference`.
    """
    reference = getattr(function, "reference", None)
    if reference is None:
        raise TypeError(f"{getattr(function, '__name__', function)!r} is not an exercise: "
                        "decorate it with @rlcourse.exercise(number, reference=...).")
    number = function.exercise_number
    cases = list(cases)
    result = check_against_reference(function, reference, cases, number=number, **tolerances)
    if result.status == "passed":
        result.message = f"Exercise {number} `{result.name}`: fixed: it now behaves as the code without the bug " \
                         f"({len(cases)} cases)."
    elif check_against_reference(function, planted, cases, number=number, **tolerances).passed:
        result = CheckResult(number, result.name, "not done",
                             f"Exercise {number} `{result.name}`: not fixed yet: it still behaves as the code with "
                             "the bug in every case. Read it line by line against what the curves above show.")
    else:
        result.message += "\n  (your edit changed what the function does, but not into what it should do)"
    return _report(result)


def _to_numpy(value):
    if hasattr(value, "detach"):
        return value.detach().cpu().numpy()
    return value


def _difference(expected, got, rtol: float, atol: float) -> str | None:
    """None when ``got`` matches ``expected``; otherwise a short reason that says where."""
    if isinstance(expected, (int, float)) and not isinstance(expected, bool) and type(got).__name__ == "Tensor":
        return (f"expected a Python number ({type(expected).__name__}), got a {_kind(got)}: the trainer records "
                "this value in its history, so return a plain number (.item())")
    if _is_array(expected) and not _is_array(got) and getattr(expected, "ndim", 0) > 0:
        return f"expected a {_kind(expected)}, got {_kind(got)}"
    if _is_array(expected) and _is_array(got) and getattr(expected, "ndim", 0) > 0 and _kind(expected) != _kind(got):
        return f"expected a {_kind(expected)}, got a {_kind(got)}"
    expected, got = _to_numpy(expected), _to_numpy(got)
    if hasattr(expected, "_fields") or (dataclasses.is_dataclass(expected) and not isinstance(expected, type)):
        if type(got) is not type(expected):
            return f"expected a {type(expected).__name__}, got {type(got).__name__}"
        names = expected._fields if hasattr(expected, "_fields") else [f.name for f in dataclasses.fields(expected)]
        for field_name in names:
            reason = _difference(getattr(expected, field_name), getattr(got, field_name), rtol, atol)
            if reason:
                return f"field {field_name!r}: {reason}"
        return None
    if isinstance(expected, Mapping):
        return _mapping_difference(expected, got, rtol, atol)
    if isinstance(expected, (tuple, list)) and not _is_numeric_sequence(expected):
        return _sequence_difference(expected, got, rtol, atol)
    if isinstance(expected, (np.ndarray, int, float, np.number, list, tuple)) and not isinstance(expected, bool):
        try:
            e = np.asarray(expected, dtype=float)
            g = np.asarray(got, dtype=float)
        except (TypeError, ValueError):
            return f"expected numbers, got {type(got).__name__}"
        if e.shape != g.shape:
            return f"shape {g.shape} instead of {e.shape}"
        if isinstance(expected, np.ndarray) and expected.ndim > 0 and isinstance(got, np.ndarray) \
                and got.dtype != expected.dtype:
            return f"dtype {got.dtype} instead of {expected.dtype}"
        if not np.allclose(e, g, rtol=rtol, atol=atol, equal_nan=True):
            worst = int(np.argmax(np.abs(e - g))) if e.size else 0
            where = _position(worst, e.shape)
            return (f"largest difference {np.max(np.abs(e - g)):.3g} {where}: expected "
                    f"{e.flat[worst]:.6g}, got {g.flat[worst]:.6g}") if e.ndim else f"difference {abs(e - g):.3g}"
        return None
    if expected is None and got is not None:
        return f"expected None, got {_short(got, 60)}"
    try:
        same = expected == got
        return None if bool(same) else "values differ"
    except Exception:  # objects whose == is not a yes or no (arrays inside): compare what they hold
        return None if _short(expected) == _short(got) else "values differ"


def _mapping_difference(expected: Mapping, got, rtol: float, atol: float) -> str | None:
    if not isinstance(got, Mapping):
        return f"expected a dict with keys {sorted(map(str, expected))}, got {type(got).__name__}"
    missing, extra = [k for k in expected if k not in got], [k for k in got if k not in expected]
    if missing or extra:
        return ", ".join(part for part in (f"missing keys {missing}" if missing else "",
                                           f"extra keys {extra}" if extra else "") if part)
    for key in expected:
        reason = _difference(expected[key], got[key], rtol, atol)
        if reason:
            return f"key {key!r}: {reason}"
    return None


def _sequence_difference(expected: tuple | list, got, rtol: float, atol: float) -> str | None:
    if not isinstance(got, (tuple, list)):
        return f"expected a {type(expected).__name__} of {len(expected)} items, got {type(got).__name__}"
    if len(got) != len(expected):
        return f"a {type(got).__name__} of {len(got)} items instead of {len(expected)}"
    for i, (e, g) in enumerate(zip(expected, got)):
        reason = _difference(e, g, rtol, atol)
        if reason:
            return f"item {i}: {reason}"
    return None


def _is_array(value) -> bool:
    return isinstance(value, np.ndarray) or type(value).__name__ == "Tensor"


def _kind(value) -> str:
    if type(value).__name__ == "Tensor":
        return f"torch tensor ({str(value.dtype).replace('torch.', '')})"
    if isinstance(value, np.ndarray):
        return f"numpy array ({value.dtype})"
    return type(value).__name__


def _is_numeric_sequence(value) -> bool:
    return all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value)


def _short(value, limit: int = 160) -> str:
    """``value`` in a line a learner can read: numbers and arrays as they are, objects by what they are
    (a network by its class and size, a function by its name, a config by the settings that are not its
    defaults), never a repr with a memory address or a module's layers."""
    seed = _generator_seed(value)
    if seed is not None:
        return seed
    if type(value).__module__.startswith("torch.optim"):
        return f"{type(value).__name__}(lr={value.param_groups[0].get('lr')})"
    if isinstance(value, (float, np.floating)) and len(repr(float(value))) > 10:
        return f"{float(value):.6g}"  # 0.141114, not 0.14111438393592834
    if isinstance(value, Mapping) and value and all(isinstance(v, (float, np.floating)) for v in value.values()):
        value = {k: float(f"{v:.6g}") for k, v in value.items()}  # a loss's statistics: six digits, not seventeen
    described = _described(value)
    if described is not None:
        return described if len(described) <= limit else described[: limit - 3] + "..."
    value = _to_numpy(value)
    if isinstance(value, np.ndarray):
        with np.printoptions(precision=4, threshold=12, edgeitems=3):
            text = f"array{value.shape} {value}" if value.ndim else repr(value.item())
    else:
        text = repr(value)
    if " at 0x" in text or "\n" in text.strip():  # an object's default repr, or a layout over lines
        text = f"a {type(value).__name__}"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _described(value) -> str | None:
    """A short description of an object whose repr says little (None for numbers, arrays, text, containers)."""
    import torch

    if isinstance(value, torch.nn.Module):
        size = sum(p.numel() for p in value.parameters())
        return f"a {type(value).__name__} ({size:,} parameters)"
    if isinstance(value, (types.FunctionType, types.BuiltinFunctionType, types.MethodType)):
        return f"function {getattr(value, '__qualname__', getattr(value, '__name__', '?'))}"
    if isinstance(value, functools.partial):
        return f"partial({_described(value.func) or type(value.func).__name__})"
    if isinstance(value, type):
        return f"class {value.__name__}"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _dataclass_summary(value)
    if hasattr(value, "_fields") and isinstance(value, tuple):
        return f"a {type(value).__name__} ({', '.join(value._fields)})" if any(
            _described(v) or _is_array(v) for v in value) else None
    return None


def _dataclass_summary(value) -> str:
    """A dataclass whose fields all have defaults (settings, a trainer's functions) by the fields that differ from
    them (``DQNConfig(gamma=0.9)``); one holding data (a batch) by its fields' names (``a Batch (observations, ...)``)."""
    fields = dataclasses.fields(value)
    defaults = {}
    for f in fields:
        if f.default is not dataclasses.MISSING:
            defaults[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            defaults[f.name] = f.default_factory()
    if len(defaults) < len(fields):
        return f"a {type(value).__name__} ({', '.join(f.name for f in fields)})"
    changed = []
    for f in fields:
        current = getattr(value, f.name)
        try:
            same = bool(current == defaults[f.name])
        except Exception:
            same = current is defaults[f.name]
        if not same:
            changed.append(f"{f.name}={_short(current, 40)}")
    return f"{type(value).__name__}({', '.join(changed)})" + ("" if changed else " (its defaults)")


def _generator_seed(value) -> str | None:
    """A random generator shown by its seed (``torch.Generator(seed=3)``), not its address; None for other values."""
    if type(value).__name__ == "Generator" and hasattr(value, "initial_seed"):
        return f"torch.Generator(seed={value.initial_seed()})"
    if isinstance(value, np.random.Generator):
        entropy = getattr(getattr(value.bit_generator, "seed_seq", None), "entropy", None)
        return f"np.random.default_rng({entropy})" if entropy is not None else "np.random.Generator(...)"
    return None


def _describe_inputs(args: tuple, kwargs: Mapping) -> str:
    parts = [_short(a, 60) for a in args] + [f"{k}={_short(v, 60)}" for k, v in kwargs.items()]
    return ", ".join(parts)


# ---- after training: whose code ran ---------------------------------------------------------
def functions_used(functions) -> list[dict[str, str]]:
    """For each field of a trainer's functions dataclass (``PGFunctions``, ``DDPGFunctions``, ...), whose code it is.

    Returns one row per field: ``piece`` (the field), ``exercise`` (its number and name, or "")
    and ``ran``: the learner's code with the number of calls it answered, the reference because
    the exercise is not done yet, the course's reference (the field's default), or a function of
    the learner's own that is not an exercise, or "not called" (a piece the run's settings do not use).
    Calls are counted since the exercise's cell ran.
    """
    if not (dataclasses.is_dataclass(functions) and not isinstance(functions, type)):
        raise TypeError(f"expected the functions a trainer ran with (for example pg.PGFunctions(...)), "
                        f"got {type(functions).__name__}")
    rows = []
    for field in dataclasses.fields(functions):
        value = getattr(functions, field.name)
        number = getattr(value, "exercise_number", None)
        if number is not None:
            learner_calls, reference_calls = value.learner_calls, value.reference_calls
            if learner_calls and not reference_calls:
                ran = f"your code ({_calls(learner_calls)})"
            elif reference_calls and not learner_calls:
                ran = f"the reference: your exercise is not done yet ({_calls(reference_calls)})"
            elif learner_calls:
                ran = f"your code ({_calls(learner_calls)}) and the reference ({_calls(reference_calls)}, not done then)"
            else:
                ran = "not called since its cell ran (these settings may not use it: double DQN, say, calls its own target instead of the plain one)"
            exercise_name = f"{number} `{value.learner_function.__name__}`"
        else:
            exercise_name = ""
            ran = ("the course's reference" if value is field.default
                   else f"your own `{getattr(value, '__name__', type(value).__name__)}` (not an exercise, not checked)")
        rows.append({"piece": field.name, "exercise": exercise_name, "ran": ran})
    return rows


def _calls(count: int) -> str:
    return f"{count:,} call" + ("" if count == 1 else "s")


def report_functions_used(functions) -> list[dict[str, str]]:
    """Show, after training, which pieces of ``functions`` were the learner's code (a Markdown table in a notebook)."""
    rows = functions_used(functions)
    title = f"**Whose code the training ran** ({type(functions).__name__}):"
    lines = [title, "", "| piece | exercise | ran |", "| --- | --- | --- |"]
    lines += [f"| `{row['piece']}` | {row['exercise'] or '-'} | {row['ran']} |" for row in rows]
    text = "\n".join(lines)
    try:
        from IPython import get_ipython
        from IPython.display import Markdown, display
    except ImportError:
        get_ipython = None
    if get_ipython is not None and get_ipython() is not None:
        display(Markdown(text))
    else:
        print(text)
    return rows
