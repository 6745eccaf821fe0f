"""Lesson 01's find-the-bug: the planted update (the advantage's sign flipped) is the learner's shipped code, it
trains without an error, and the stored curves of its full run are there beside a healthy run's."""

import copy
import json

import nbformat
import numpy as np
import pytest
import torch

import rlcourse
from rlcourse.algos import policy_gradient as pg
from rlcourse.curves import stored_curves
from rlcourse.exercises import check_against_reference
from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import lesson_01

FIELDS = ["env_steps", "mean_return", "point_win_rate", "entropy", "return_std", "advantage_std", "loss"]


def update_case(value_head: bool, optimizer: str, seed: int, config: pg.TrainConfig) -> dict:
    """A small network (D = 30, H = 6, A = 2), its optimiser and a batch of B = 10 steps with generic values."""
    generator = torch.Generator().manual_seed(seed)
    network = pg.PolicyNetwork(input_size=30, hidden_size=6, value_head=value_head)
    with torch.no_grad():
        network.logits_layer.weight.normal_(0.0, 0.5, generator=generator)
    make = {"adam": lambda p: torch.optim.Adam(p, lr=0.01), "sgd": lambda p: torch.optim.SGD(p, lr=0.5)}[optimizer]
    counts = torch.tensor([2, 1, 3, 0, 4, 2, 1, 3, 2, 1])
    rewards = np.array([0, 0, -1.0, 0, 1.0, 0, 0, -1.0, 0, 1.0])
    batch = pg.Batch(indices=torch.randint(0, 30, (int(counts.sum()),), generator=generator),
                     offsets=torch.cumsum(counts, 0) - counts,
                     signs=torch.randint(0, 2, (int(counts.sum()),), generator=generator).float() * 2 - 1,
                     actions=torch.randint(0, 2, (10,), generator=generator),
                     reward_to_go=torch.from_numpy(pg.discounted_reward_to_go(rewards, 0.8)))
    return dict(policy=network, optimizer=make(network.parameters()), batch=batch, config=config,
                functions=pg.PGFunctions())


def cases() -> list[dict]:
    return [update_case(True, "adam", 0, pg.TrainConfig()),
            update_case(True, "sgd", 1, pg.TrainConfig(value_coef=0.25, entropy_coef=0.05)),
            update_case(False, "sgd", 2, pg.TrainConfig.plain())]


def shipped_update():
    """The find-the-bug function as the learner's notebook (notebooks/, generated) ships it."""
    notebook = nbformat.read(REPO_ROOT / "notebooks" / "01_policy_gradient_pong.ipynb", as_version=4)
    [cell] = [c for c in notebook.cells if c.get("id") == "lesson01-find-the-bug"]
    assert "BUG" not in cell.source and "FIX" not in cell.source
    namespace = {"rlcourse": rlcourse, "pg": pg, "torch": torch, "np": np}
    exec(compile(cell.source, "<lesson01-find-the-bug>", "exec"), namespace)  # noqa: S102 (our own notebook)
    return namespace["suspect_update_policy"]


def test_the_planted_update_behaves_as_the_learners_shipped_code():
    shipped = shipped_update()
    assert check_against_reference(shipped, lesson_01.planted_update_policy, cases(), calls=3).passed
    assert not check_against_reference(shipped, pg.update_policy, cases(), calls=3).passed


def test_the_planted_update_differs_from_the_reference_only_with_a_baseline():
    plain = [update_case(False, "adam", 3, pg.TrainConfig.plain())]
    assert check_against_reference(lesson_01.planted_update_policy, pg.update_policy, plain, calls=2).passed
    with_baseline = [update_case(True, "adam", 3, pg.TrainConfig())]
    assert not check_against_reference(lesson_01.planted_update_policy, pg.update_policy, with_baseline).passed


def test_the_planted_step_moves_the_policy_against_the_reference_step_and_leaves_the_baseline_alone():
    """With plain gradient descent and no entropy bonus, the policy's head moves by exactly minus the reference's
    step, while the value head moves as the reference's and the statistics are the same: nothing looks broken."""
    config = pg.TrainConfig(entropy_coef=0.0)
    planted = update_case(True, "sgd", 4, config)
    reference = copy.deepcopy(planted)  # the same weights (the network draws some from the global generator)
    start = {name: value.clone() for name, value in planted["policy"].state_dict().items()}
    planted_stats = lesson_01.planted_update_policy(**planted)
    reference_stats = pg.update_policy(**reference)
    moved = {name: planted["policy"].state_dict()[name] - start[name] for name in start}
    reference_moved = {name: reference["policy"].state_dict()[name] - start[name] for name in start}
    torch.testing.assert_close(moved["logits_layer.weight"], -reference_moved["logits_layer.weight"])
    assert reference_moved["logits_layer.weight"].abs().max() > 1e-4
    torch.testing.assert_close(moved["value_layer.weight"], reference_moved["value_layer.weight"])
    assert planted_stats["advantage_std"] == pytest.approx(reference_stats["advantage_std"], rel=1e-5)
    assert planted_stats["entropy"] == pytest.approx(reference_stats["entropy"], rel=1e-6)


def test_a_short_run_with_the_planted_update_trains_without_an_error():
    config = pg.TrainConfig(num_envs=4, batch_steps=150, hidden_size=16)
    _, history = pg.train(config, seed=0, max_env_steps=600, progress=False,
                          functions=pg.PGFunctions(update_policy=lesson_01.planted_update_policy))
    assert len(history.entropy) == len(history.env_steps) >= 2
    assert np.all(np.isfinite(history.loss)) and np.all(np.isfinite(history.advantage_std))


def test_find_the_bug_asks_what_the_curves_show_before_the_code():
    (question,) = lesson_01.FIND_THE_BUG.questions
    assert "learns to lose" in question.choices[question.answer]
    assert 3 <= len(question.choices) <= 4


def test_the_stored_curves_hold_a_healthy_and_a_buggy_full_run():
    path = REPO_ROOT / "results" / "01_curves_find_the_bug.json"
    assert path.is_file(), "results/01_curves_find_the_bug.json is missing: store a full run's curves"
    assert path.stat().st_size < 200_000, "keep the stored curves small: the history's rows, not per-step data"
    assert json.loads(path.read_text())["lesson"] == "01"
    runs = stored_curves("01", "find_the_bug")
    assert set(runs) == {"healthy (your run)", "with the planted bug"}
    healthy, buggy = runs["healthy (your run)"], runs["with the planted bug"]
    for run in (healthy, buggy):
        assert set(FIELDS) <= set(run)
        assert 20 <= len(run["env_steps"]) <= 500
        assert len({len(values) for values in run.values()}) == 1
    assert abs(healthy["env_steps"][-1] - buggy["env_steps"][-1]) <= 0.02 * buggy["env_steps"][-1]  # same budget
    tail = lambda run, field: float(np.nanmean(run[field][-len(run[field]) // 10:]))  # noqa: E731
    # What the lesson's text says of them: the run with the bug wins fewer points, fewer than where it started.
    assert tail(buggy, "point_win_rate") < tail(healthy, "point_win_rate")
    assert tail(buggy, "point_win_rate") < float(np.nanmean(buggy["point_win_rate"][:len(buggy["env_steps"]) // 10]))
    assert tail(buggy, "entropy") < buggy["entropy"][0]  # its policy learned: the entropy fell
