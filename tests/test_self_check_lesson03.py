"""Lesson 03's find-the-bug exercise (3.10) and the history's critic diagnostics.

The planted function behaves as the learner's shipped cell, ``check_fix`` tells the shipped code (not done), the fix
(passed) and realistic wrong fixes (failed) apart, and the stored curves hold both runs; then the diagnostics the
signals section reads are what their docstrings say.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json

import gymnasium as gym
import nbformat
import numpy as np
import pytest
import torch

import rlcourse
from rlcourse.algos import ddpg
from rlcourse.curves import stored_curves
from rlcourse.envs.quadrotor_hover import QuadrotorHoverEnv
from rlcourse.exercises import check_against_reference
from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import lesson_03

NOTEBOOK = "03_ddpg_hover.ipynb"
FUNCTION_CELL, CHECK_CELL = "lesson03-find-the-bug-1", "lesson03-find-the-bug-2"
CASE_CELLS = ["lesson03-ddpg-update-2", "lesson03-td3-update-2"]  # update_check_case and the configurations
PLANTED_LINE = "for parameter, target_parameter in zip(target.parameters(), network.parameters()):"
FIXED_LINE = "for parameter, target_parameter in zip(network.parameters(), target.parameters()):"
AVERAGE_LINE = "target_parameter.copy_(config.tau * parameter + (1.0 - config.tau) * target_parameter)"


def cells(folder: str) -> dict[str, str]:
    return {cell.get("id"): cell.source for cell in nbformat.read(REPO_ROOT / folder / NOTEBOOK, as_version=4).cells}


def function_from(source: str):
    """The exercise ``td3_learning_step`` that the cell ``source`` defines (the decorated function)."""
    namespace = {"rlcourse": rlcourse, "ddpg": ddpg, "torch": torch, "np": np}
    exec(compile(source, f"{NOTEBOOK}:{FUNCTION_CELL}", "exec"), namespace)  # noqa: S102 (our own notebook)
    return namespace["td3_learning_step"]


@functools.cache
def check_cases() -> tuple[list, dict, object]:
    """The solution's check cell's cases, its options and its ``planted``, with ``rlcourse.check_fix`` recording them."""
    source = cells("solutions")
    recorded = {}
    namespace = {"rlcourse": rlcourse, "ddpg": ddpg, "torch": torch, "np": np, "dataclasses": dataclasses,
                 "lesson_03": lesson_03, "ddpg_update": ddpg.update, "td3_update": ddpg.update}
    real_check, real_check_fix = rlcourse.check, rlcourse.check_fix
    rlcourse.check = lambda *args, **kwargs: None
    rlcourse.check_fix = lambda function, cases, planted, **options: recorded.update(
        function=function, cases=list(cases), planted=planted, options=options)
    try:
        for cell_id in [*CASE_CELLS, FUNCTION_CELL, CHECK_CELL]:
            exec(compile(source[cell_id], f"{NOTEBOOK}:{cell_id}", "exec"), namespace)  # noqa: S102
    finally:
        rlcourse.check, rlcourse.check_fix = real_check, real_check_fix
    return recorded["cases"], recorded["options"], recorded["planted"]


def fresh_cases() -> list:
    """Deep copies, so that no test sees what another test's calls did to the cases."""
    import copy

    return copy.deepcopy(check_cases()[0])


def check_fix(function):
    _, options, planted = check_cases()
    return rlcourse.check_fix(function, fresh_cases(), planted=planted, **options)


@pytest.fixture(autouse=True)
def lenient_checks(monkeypatch):
    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)  # a check's outcome is what these tests look at


def shipped_source() -> str:
    return cells("notebooks")[FUNCTION_CELL]


def edited(old: str, new: str):
    """The learner's shipped function with one edit."""
    source = shipped_source()
    assert source.count(old) == 1, old
    return function_from(source.replace(old, new))


def test_the_check_uses_the_planted_function_and_cases_that_move_the_targets():
    cases, options, planted = check_cases()
    assert planted is lesson_03.planted_td3_learning_step and options.get("calls") == 3
    for case in cases:
        config = case["config"]
        assert config.clipped_double_q and config.policy_delay > 1 and config.target_policy_noise > 0  # TD3's update
    assert any(case["update_number"] % case["config"].policy_delay == 0 for case in cases)  # the soft updates run
    assert any(case["update_number"] % case["config"].policy_delay != 0 for case in cases)  # and one that skips them


def test_the_learners_notebook_shows_the_planted_line_and_nothing_that_points_at_it():
    source = shipped_source()
    assert PLANTED_LINE in source and FIXED_LINE not in source
    assert "BUG" not in source and "FIX" not in source and "planted" not in source.lower()
    solution = cells("solutions")[FUNCTION_CELL]
    assert FIXED_LINE in solution and f"# BUG: {PLANTED_LINE}" in solution


def test_the_planted_function_behaves_as_the_learners_shipped_code():
    shipped = function_from(shipped_source())
    result = check_against_reference(shipped, lesson_03.planted_td3_learning_step, fresh_cases(), calls=3)
    assert result.passed, result.message
    # and it is the same code, line for line, but for the decorator and the docstring
    body = [line.strip() for line in inspect.getsource(lesson_03.planted_td3_learning_step).splitlines()]
    for line in shipped_source().splitlines()[6:]:
        assert line.strip() in body, line
    assert "swap" not in lesson_03.planted_td3_learning_step.__name__


def test_the_planted_function_differs_from_the_reference_on_the_cases():
    result = check_against_reference(lesson_03.planted_td3_learning_step, ddpg.update, fresh_cases(), calls=3)
    assert result.status == "failed"


def test_check_fix_says_not_done_for_the_shipped_code_and_passed_for_the_solution():
    assert check_fix(function_from(shipped_source())).status == "not done"
    assert check_fix(function_from(cells("solutions")[FUNCTION_CELL])).status == "passed"


@pytest.mark.parametrize("old, new", [
    (PLANTED_LINE, FIXED_LINE.replace("zip(network.parameters(), target.parameters())",
                                      "zip(network.parameters(), network.parameters())")),  # averages a net with itself
    (AVERAGE_LINE, "target_parameter.copy_((1.0 - config.tau) * parameter + config.tau * target_parameter)"),  # weights
    (AVERAGE_LINE, "target_parameter.copy_(parameter)"),  # a hard copy: the wrong line, and no averaging at all
    ("torch.minimum(next_q1, next_q2)", "torch.maximum(next_q1, next_q2)"),  # the wrong line: fix 1 undone
    ("-config.target_noise_clip, config.target_noise_clip)", "-1.0, 1.0)"),  # the wrong line: the noise's clip
    ("if update_number % config.policy_delay == 0:", "if True:"),  # the wrong line: the delay dropped
])
def test_a_wrong_fix_fails(old, new):
    assert check_fix(edited(old, new)).status == "failed"


def test_a_fix_of_the_right_line_that_overcorrects_fails():
    # the loop bound right, and also the averaging's weights swapped "to make sure"
    both = shipped_source().replace(PLANTED_LINE, FIXED_LINE).replace(
        AVERAGE_LINE, "target_parameter.copy_((1.0 - config.tau) * parameter + config.tau * target_parameter)")
    assert check_fix(function_from(both)).status == "failed"


@pytest.mark.parametrize("old, new", [
    (PLANTED_LINE, FIXED_LINE),
    (PLANTED_LINE + "\n                    " + AVERAGE_LINE,
     FIXED_LINE + "\n                    target_parameter.lerp_(parameter, config.tau)"),
    (PLANTED_LINE + "\n                    " + AVERAGE_LINE,
     "for target_parameter, parameter in zip(target.parameters(), network.parameters()):\n"
     "                    " + AVERAGE_LINE),  # the names swapped instead of the zip's order
    (AVERAGE_LINE, "parameter.copy_(config.tau * target_parameter + (1.0 - config.tau) * parameter)"),  # the names
])
def test_a_right_fix_passes(old, new):
    assert check_fix(edited(old, new)).status == "passed"


def test_a_rewrite_that_keeps_the_bug_is_still_not_done():
    rewritten = edited(AVERAGE_LINE, "target_parameter.mul_(1.0 - config.tau).add_(parameter, alpha=config.tau)")
    assert check_fix(rewritten).status == "not done"


def test_the_stored_curves_hold_both_runs_with_the_signals_the_lesson_plots():
    path = REPO_ROOT / "results" / "03_curves_find_the_bug.json"
    assert path.is_file(), "make it with a full-budget run (results/03_research.md says how)"
    assert path.stat().st_size < 100_000
    runs = stored_curves("03", "find_the_bug")
    assert set(runs) == {"healthy TD3 (section 10)", "the planted bug"}
    fields = {"log_steps", "log_mean_q", "log_critic_loss", "log_actor_loss", "eval_returns", "start_q_minus_return",
              "flight_length"}
    for label, run in runs.items():
        assert set(run) == fields, label
        assert len({len(values) for values in run.values()}) == 1 and 5 <= len(run["log_steps"]) <= 500, label
        assert run["log_steps"] == sorted(run["log_steps"])
    healthy, planted = runs["healthy TD3 (section 10)"], runs["the planted bug"]
    assert healthy["log_steps"] == planted["log_steps"]  # the same env-step budget
    assert json.loads(path.read_text())["lesson"] == "03"
    # the shapes the lesson's text reads off them: a critic that sees one step ahead
    assert planted["log_critic_loss"][-1] < healthy["log_critic_loss"][-1] / 10  # its easy targets, fitted ever better
    assert np.ptp(planted["log_mean_q"]) < np.ptp(healthy["log_mean_q"]) / 3  # a Q that hardly moves
    assert np.nanmean(planted["start_q_minus_return"]) > np.nanmean(healthy["start_q_minus_return"]) + 5  # promises


class RecordingEnv(gym.Wrapper):
    """Keeps every episode's first observation, first action and rewards."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[dict] = []

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.episodes.append({"observation": observation, "action": None, "rewards": []})
        return observation, info

    def step(self, action):
        episode = self.episodes[-1]
        if episode["action"] is None:
            episode["action"] = np.array(action, dtype=np.float32)
        result = self.env.step(action)
        episode["rewards"].append(float(result[1]))
        return result


@pytest.mark.parametrize("reward_scale", [1.0, 0.1])
def test_the_history_holds_each_episodes_start_q_and_discounted_return(tmp_path, reward_scale):
    recording = RecordingEnv(QuadrotorHoverEnv(max_episode_steps=40))
    config = ddpg.DDPGConfig.plain(hidden_sizes=(16, 16), batch_size=16, learning_starts=10_000, eval_every_steps=300,
                                   eval_episodes=1, reward_scale=reward_scale, gamma=0.95)
    agent, history = ddpg.train(lambda: recording, config, seed=0, max_env_steps=300, checkpoint_dir=tmp_path,
                                evaluation_env=QuadrotorHoverEnv(max_episode_steps=40), progress=False)
    assert history.updates == 0  # the critic never moved: the final one is the one each start was valued with
    finished = recording.episodes[:len(history.episode_end_steps)]
    assert len(history.episode_start_q) == len(history.episode_discounted_returns) == len(finished) > 3
    for episode, start_q, discounted in zip(finished, history.episode_start_q, history.episode_discounted_returns):
        rewards = np.array(episode["rewards"])
        assert discounted == pytest.approx(reward_scale * np.sum(0.95 ** np.arange(len(rewards)) * rewards), rel=1e-6)
        with torch.no_grad():
            expected = agent.critics[0](torch.as_tensor(np.asarray(episode["observation"], dtype=np.float32)[None]),
                                        torch.from_numpy(episode["action"][None])).item()
        assert start_q == pytest.approx(expected, abs=1e-6)


def test_the_log_rows_come_every_thousand_updates(tmp_path):
    config = ddpg.DDPGConfig(hidden_sizes=(8, 8), batch_size=8, learning_starts=100, eval_every_steps=2_000,
                             eval_episodes=1)  # TD3: the actor moves every second update
    _, history = ddpg.train(lambda: QuadrotorHoverEnv(max_episode_steps=50), config, seed=0, max_env_steps=2_350,
                            checkpoint_dir=tmp_path, progress=False)
    assert history.updates == 2_250 and ddpg.LOG_EVERY_UPDATES == 1_000
    assert history.log_steps == [1_100, 2_100]
    for name in ("log_critic_loss", "log_actor_loss", "log_mean_q"):
        values = getattr(history, name)
        assert len(values) == 2 and np.all(np.isfinite(values))
