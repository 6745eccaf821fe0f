"""Lesson 01's exercise checks against realistic wrong answers (each must fail) and correct variants (must pass).

Each wrong answer is the solution notebook's exercise cell with a line or a few changed; the check is the
notebook's own check cell (tests/lesson_checks.py runs both).
"""

import nbformat
import pytest
from lesson_checks import LessonCells, every  # tests/ is on the path under pytest

from rlcourse.paths import REPO_ROOT

EXERCISES = {  # exercise cell: its check cell
    "preprocess": ("cell-10", "cell-11"),
    "reward_to_go": ("cell-15", "cell-16"),
    "sample": ("cell-18", "cell-19"),
    "predict": ("cell-18", "cell-19"),  # the same cells: the check cell checks both
    "loss": ("cell-22", "cell-23"),
    "update": ("lesson01-update", "lesson01-update-check"),
    "play_games": ("cell-30", "cell-31"),
}


@pytest.fixture(scope="module")
def lesson():
    return LessonCells("01_policy_gradient_pong", setup=("cell-01", "cell-02"))


def passes(lesson, exercise: str, replacements) -> bool:
    return lesson.check_passes(*EXERCISES[exercise], replacements)


@pytest.mark.parametrize("exercise", EXERCISES)
def test_the_solution_passes_its_check(lesson, exercise):
    assert passes(lesson, exercise, ())


PREPROCESS = "    image = ((red != 144) & (red != 109)).astype(np.float32)"
PREPROCESS_WRONG = {
    "only the field's background 144 erased": [(PREPROCESS, "    image = (red != 144).astype(np.float32)")],
    "only ALE's other background 109 erased": [(PREPROCESS, "    image = (red != 109).astype(np.float32)")],
    "lit means brighter than the background": [(PREPROCESS, "    image = (red > 144).astype(np.float32)")],
    "the crop one row early": [("frame[35:195:2, ::2, 0]", "frame[34:194:2, ::2, 0]")],
    "the odd columns": [("frame[35:195:2, ::2, 0]", "frame[35:195:2, 1::2, 0]")],
    "the green channel": [("frame[35:195:2, ::2, 0]", "frame[35:195:2, ::2, 1]")],
    "uint8 instead of float32": [(".astype(np.float32)", ".astype(np.uint8)")],
    "flatten ignored": [("return image.reshape(6400) if flatten else image", "return image.reshape(6400)")],
    "Karpathy's prepro in place: the screen itself is overwritten": [
        (PREPROCESS, "    red[red == 144] = 0\n    red[red == 109] = 0\n    red[red != 0] = 1\n"
                     "    image = red.astype(np.float32)")],
}
PREPROCESS_RIGHT = {
    "np.isin": [(PREPROCESS, "    image = (~np.isin(red, (144, 109))).astype(np.float32)")],
    "Karpathy's prepro on a copy": [
        ("red = frame[35:195:2, ::2, 0]", "red = frame[35:195][::2, ::2, 0].copy()"),
        (PREPROCESS, "    red[red == 144] = 0\n    red[red == 109] = 0\n    image = (red != 0).astype(np.float32)")],
}




RESTART = "        if rewards[t] != 0:\n            running = 0.0  # a point ended here: the next steps belong to another point\n"
ACCUMULATE = "        running = running * gamma + rewards[t]\n        reward_to_go[t] = running\n"
REWARD_TO_GO_WRONG = {
    "no restart at a point (PARL's calc_reward_to_go)": [(RESTART, "")],
    "restarts only where a point was won": [("if rewards[t] != 0:", "if rewards[t] > 0:")],
    "forwards in time": [("for t in reversed(range(len(rewards))):", "for t in range(len(rewards)):")],
    "restarts one step late": [(RESTART + ACCUMULATE,
                                ACCUMULATE + "        if rewards[t] != 0:\n            running = 0.0\n")],
    "the reward discounted too": [("running * gamma + rewards[t]", "(running + rewards[t]) * gamma")],
    "float64 instead of float32": [("reward_to_go = np.zeros_like(rewards)", "reward_to_go = np.zeros(len(rewards))")],
}
REWARD_TO_GO_RIGHT = {
    "one conditional expression": [(RESTART + "        running = running * gamma + rewards[t]\n",
                                    "        running = rewards[t] if rewards[t] != 0 else running * gamma\n")],
    "computed in float64, returned as float32": [
        ("rewards = np.asarray(rewards, dtype=np.float32)", "rewards = np.asarray(rewards, dtype=np.float64)"),
        ("    return reward_to_go", "    return reward_to_go.astype(np.float32)")],
}




SAMPLE = "    return torch.multinomial(torch.softmax(logits, dim=-1), 1, generator=generator).squeeze(-1)"
SAMPLE_WRONG = {
    "softmax over the rows (dim=0)": [("torch.softmax(logits, dim=-1), 1", "torch.softmax(logits, dim=0), 1")],
    "greedy: the most likely action": [(SAMPLE, "    return logits.argmax(dim=-1)")],
    "uniform over the actions": [(SAMPLE, "    return torch.randint(0, logits.shape[-1], (len(logits),), generator=generator)")],
    "a temperature of 2": [("torch.softmax(logits, dim=-1), 1", "torch.softmax(logits / 2, dim=-1), 1")],
    "sigmoids for probabilities": [("torch.softmax(logits, dim=-1), 1", "torch.sigmoid(logits), 1")],
    "its own generator, seeded afresh at every call": [
        ("1, generator=generator)", "1, generator=torch.Generator().manual_seed(0))")],
    "(B, 1) instead of (B,)": [(".squeeze(-1)\n", "\n")],
    # issue 41: the right distribution, but from the global random state: a seeded run would not repeat
    "the generator ignored (torch.multinomial without it)": [("1, generator=generator)", "1)")],
    "the generator ignored (torch.distributions.Categorical, which takes none)": [
        (SAMPLE, "    return torch.distributions.Categorical(logits=logits).sample()")],
    "one uniform for the whole batch (inverse of the cumulative distribution)": [
        (SAMPLE, "    uniform = torch.rand(1, 1, generator=generator)\n"
                 "    below = (uniform > torch.softmax(logits, dim=-1).cumsum(dim=-1)).sum(dim=-1)\n"
                 "    return below.clamp(max=logits.shape[-1] - 1)")],
}
SAMPLE_RIGHT = {
    "the Gumbel-max trick": [(SAMPLE, "    uniform = torch.rand(logits.shape, generator=generator)\n"
                                      "    return (logits - torch.log(-torch.log(uniform))).argmax(dim=-1)")],
    "the inverse of the cumulative distribution": [
        (SAMPLE, "    uniform = torch.rand(len(logits), 1, generator=generator)\n"
                 "    below = (uniform > torch.softmax(logits, dim=-1).cumsum(dim=-1)).sum(dim=-1)\n"
                 "    return below.clamp(max=logits.shape[-1] - 1)")],
}




PREDICT = "    return logits.argmax(dim=-1)"
PREDICT_WRONG = {
    "the least likely action": [(PREDICT, "    return logits.argmin(dim=-1)")],
    "the argmax over the rows": [(PREDICT, "    return logits.argmax(dim=0)")],
    "a sample instead of the most likely": [(PREDICT, "    return torch.multinomial(torch.softmax(logits, dim=-1), 1).squeeze(-1)")],
    "(B, 1) instead of (B,)": [(PREDICT, "    return logits.argmax(dim=-1, keepdim=True)")],
    "the largest logit instead of its index": [(PREDICT, "    return logits.max(dim=-1).values")],
}
PREDICT_RIGHT = {
    "torch.max's indices": [(PREDICT, "    return torch.max(logits, dim=-1).indices")],
    "the argmax of the probabilities": [(PREDICT, "    return torch.softmax(logits, dim=-1).argmax(dim=1)")],
}


LOSS = "    return -(log_probs * advantages.detach()).mean()"
LOG_PROBS = "    log_probs = torch.log_softmax(logits, dim=-1).gather(1, actions.unsqueeze(1)).squeeze(1)"
LOSS_WRONG = {
    "the right value through .item()": [(LOSS, "    return torch.tensor(-(log_probs * advantages.detach()).mean().item())")],
    "the right value through numpy": [
        (LOSS, "    return torch.tensor(-np.mean(log_probs.detach().numpy() * advantages.numpy()))")],
    "the logits detached": [("torch.log_softmax(logits, dim=-1)", "torch.log_softmax(logits.detach(), dim=-1)")],
    "the advantages not detached": [("advantages.detach()", "advantages")],
    "the sign flipped": [(LOSS, "    return (log_probs * advantages.detach()).mean()")],
    "a sum instead of a mean": [(LOSS, "    return -(log_probs * advantages.detach()).sum()")],
    "(B, 1) against (B,): a (B, B) broadcast": [(".squeeze(1)\n", "\n")],
    "log-softmax over the rows": [("torch.log_softmax(logits, dim=-1)", "torch.log_softmax(logits, dim=0)")],
}
LOSS_RIGHT = {
    "Categorical's log_prob": [(LOG_PROBS, "    log_probs = torch.distributions.Categorical(logits=logits).log_prob(actions)")],
    "indexing instead of gather": [(LOG_PROBS, "    log_probs = torch.log_softmax(logits, dim=-1)[torch.arange(len(actions)), actions]")],
}




ZERO_GRAD = "    optimizer.zero_grad()  # gradients add up across backward() calls: clear the last batch's\n"
VALUE_LOSS = ("    if values is not None:  # the baseline's own loss: V(s) regressed on the reward-to-go\n"
              "        loss = loss + config.value_coef * torch.nn.functional.mse_loss(values, batch.reward_to_go)\n")
ADVANTAGES = ("    if values is None:  # plain REINFORCE: the reward-to-go is the advantage, before normalising\n"
              "        raw_advantages = batch.reward_to_go.numpy()\n"
              "    else:  # the learned baseline, a constant here: how much better than V(s) expected\n"
              "        raw_advantages = (batch.reward_to_go - values.detach()).numpy()\n"
              "    advantages = torch.from_numpy(functions.normalize(raw_advantages))\n")
UPDATE_WRONG = {
    "no zero_grad: the gradients add up": [(ZERO_GRAD, "")],
    "the step before backward": [("    loss.backward()\n    optimizer.step()", "    optimizer.step()\n    loss.backward()")],
    "the baseline's loss left out": [(VALUE_LOSS, "")],
    "advantages not normalised": [("torch.from_numpy(functions.normalize(raw_advantages))", "torch.from_numpy(raw_advantages)")],
    "the baseline regressed on detached values: it never learns": [("mse_loss(values, ", "mse_loss(values.detach(), ")],
    "value_coef left out": [("loss + config.value_coef * torch", "loss + torch")],
    "the baseline's loss subtracted": [("loss = loss + config.value_coef", "loss = loss - config.value_coef")],
    "the entropy bonus with its sign flipped": [("loss - config.entropy_coef", "loss + config.entropy_coef")],
}
UPDATE_RIGHT = {
    # Harmless here: policy_gradient_loss detaches the advantages (exercise 1.4's trap), so V gets no policy gradient.
    "the baseline detached only inside the loss (normalised in torch)": [(ADVANTAGES, (
        "    raw = batch.reward_to_go if values is None else batch.reward_to_go - values\n"
        "    advantages = (raw - raw.mean()) / (raw.std(unbiased=False) + 1e-8)\n"
        "    raw_advantages = raw.detach().numpy()\n"))],
    "zero_grad before everything": [(ZERO_GRAD, ""), ("    # BEGIN SOLUTION\n", "    # BEGIN SOLUTION\n    optimizer.zero_grad()\n")],
    "the squared error written out": [("torch.nn.functional.mse_loss(values, batch.reward_to_go)",
                                       "((values - batch.reward_to_go) ** 2).mean()")],
    "normalised in torch, baseline detached": [(
        "    advantages = torch.from_numpy(functions.normalize(raw_advantages))\n",
        "    advantages = torch.from_numpy(raw_advantages)\n"
        "    advantages = (advantages - advantages.mean()) / (advantages.std(unbiased=False) + 1e-8)\n")],
}




PLAYER_RESET = '        if hasattr(choose_action, "reset"):\n            choose_action.reset()\n'
ENV_RESET = "        frame, _ = env.reset(seed=seed + game)\n"
PLAY_WRONG = {
    "never resets the player": [(PLAYER_RESET, "")],
    "seeds the first game only": [("env.reset(seed=seed + game)", "env.reset(seed=seed if game == 0 else None)")],
    "the same seed for every game": [("env.reset(seed=seed + game)", "env.reset(seed=seed)")],
    "one game too few": [("for game in range(games):", "for game in range(games - 1):")],
    "only the points won count": [("total += reward", "total += max(reward, 0.0)")],
}
PLAY_RIGHT = {
    "the player reset before the env": [(ENV_RESET + PLAYER_RESET, PLAYER_RESET + ENV_RESET)],
    "the reset looked up with getattr": [(PLAYER_RESET, '        getattr(choose_action, "reset", lambda: None)()\n')],
}


WRONG = {"preprocess": PREPROCESS_WRONG, "reward_to_go": REWARD_TO_GO_WRONG, "sample": SAMPLE_WRONG, "predict": PREDICT_WRONG,
         "loss": LOSS_WRONG,
         "update": UPDATE_WRONG, "play_games": PLAY_WRONG}
RIGHT = {"preprocess": PREPROCESS_RIGHT, "reward_to_go": REWARD_TO_GO_RIGHT, "sample": SAMPLE_RIGHT, "predict": PREDICT_RIGHT,
         "loss": LOSS_RIGHT,
         "update": UPDATE_RIGHT, "play_games": PLAY_RIGHT}


@pytest.mark.parametrize("exercise, wrong", every(WRONG))
def test_each_check_fails_realistic_wrong_answers(lesson, exercise, wrong):
    assert not passes(lesson, exercise, WRONG[exercise][wrong])


@pytest.mark.parametrize("exercise, right", every(RIGHT))
def test_each_check_passes_correct_variants(lesson, exercise, right):
    assert passes(lesson, exercise, RIGHT[exercise][right])


def test_every_exercise_has_at_least_four_wrong_answers():
    assert set(WRONG) == set(RIGHT) == set(EXERCISES)
    assert all(len(answers) >= 4 for answers in WRONG.values())


# ---- exercise 1.7, find the bug: the update with the advantage's sign planted the wrong way round ----------------
SHIPPED_ADVANTAGE = "raw_advantages = (values.detach() - batch.reward_to_go).numpy()"
FIXED_ADVANTAGE = "raw_advantages = (batch.reward_to_go - values.detach()).numpy()"
FIX_WRONG = {  # edits of the shipped code (the learner's notebook's cell) that must be "failed"
    "the entropy bonus's sign flipped instead": [("loss - config.entropy_coef", "loss + config.entropy_coef")],
    "the baseline's loss subtracted instead": [("loss + config.value_coef", "loss - config.value_coef")],
    "fixed, and the plain branch flipped too": [(SHIPPED_ADVANTAGE, FIXED_ADVANTAGE),
                                                ("raw_advantages = batch.reward_to_go.numpy()",
                                                 "raw_advantages = -batch.reward_to_go.numpy()")],
    "fixed, and the policy's loss flipped too": [
        (SHIPPED_ADVANTAGE, FIXED_ADVANTAGE),
        ("loss = functions.policy_gradient_loss(", "loss = -functions.policy_gradient_loss(")],
    # Right with a baseline (the normalisation keeps a sign), wrong without one: plain REINFORCE would learn to lose.
    "the sign undone in the policy's loss instead": [
        ("loss = functions.policy_gradient_loss(", "loss = -functions.policy_gradient_loss(")],
    "the baseline dropped instead": [(SHIPPED_ADVANTAGE, "raw_advantages = batch.reward_to_go.numpy()")],
    "fixed without the detach: numpy() of a tensor that needs its gradient": [
        (SHIPPED_ADVANTAGE, "raw_advantages = (batch.reward_to_go - values).numpy()")],
}
FIX_RIGHT = {
    "the advantage in torch, detached at the end": [
        (SHIPPED_ADVANTAGE, "raw_advantages = (batch.reward_to_go - values).detach().numpy()")],
    "the planted difference negated": [(SHIPPED_ADVANTAGE, "raw_advantages = -(values.detach() - batch.reward_to_go).numpy()")],
}


def shipped_cell_source(cell_id: str) -> str:
    """A code cell of the learner's notebook (notebooks/, generated: the planted lines as plain code)."""
    notebook = nbformat.read(REPO_ROOT / "notebooks" / "01_policy_gradient_pong.ipynb", as_version=4)
    return next(cell.source for cell in notebook.cells if cell.get("id") == cell_id)


def fix_status(lesson, source: str, replacements=()) -> str:
    """Run ``source`` (exercise 1.7's cell, changed by ``replacements``) and the notebook's check_fix cell: its status."""
    namespace = dict(lesson.namespace)
    lesson.run("lesson01-update", namespace)
    lesson.run("lesson01-update-check", namespace)  # defines update_check_case, the cases' maker
    exec("from rlcourse.self_check import lesson_01", namespace)  # noqa: S102
    for old, new in replacements:
        assert old in source, f"the find-the-bug cell has no {old!r}: the notebook changed, update the test"
        source = source.replace(old, new)
    exec(compile(source, "<lesson01-find-the-bug>", "exec"), namespace)  # noqa: S102 (our own notebook)
    check = lesson.sources["lesson01-find-the-bug-check"].strip().rstrip(";")
    return eval(compile(check, "<lesson01-find-the-bug-check>", "eval"), namespace).status  # noqa: S307


@pytest.fixture
def lenient(monkeypatch):
    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)  # a failed check returns its status, not raises


def test_the_find_the_bug_check_says_not_done_for_the_shipped_code(lesson, lenient):
    source = shipped_cell_source("lesson01-find-the-bug")
    assert SHIPPED_ADVANTAGE in source and FIXED_ADVANTAGE not in source
    assert fix_status(lesson, source) == "not done"


def test_the_find_the_bug_check_passes_the_solutions_fix(lesson, lenient):
    assert fix_status(lesson, lesson.sources["lesson01-find-the-bug"]) == "passed"


@pytest.mark.parametrize("wrong", FIX_WRONG)
def test_the_find_the_bug_check_fails_realistic_wrong_fixes(lesson, lenient, wrong):
    assert fix_status(lesson, shipped_cell_source("lesson01-find-the-bug"), FIX_WRONG[wrong]) == "failed"


@pytest.mark.parametrize("right", FIX_RIGHT)
def test_the_find_the_bug_check_passes_other_correct_fixes(lesson, lenient, right):
    assert fix_status(lesson, shipped_cell_source("lesson01-find-the-bug"), FIX_RIGHT[right]) == "passed"
