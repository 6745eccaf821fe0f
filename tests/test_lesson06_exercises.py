"""Lesson 06's exercise checks against realistic wrong answers: each must fail, and correct answers must pass.

The cases are built as the lesson's check cells build them (a policy with memory, an env whose own
time limit cuts the episodes, a small buffer grown in two parts, copies of one fresh learner and its
optimiser called several times, one small DAgger state on Hopper), with the rlcourse.check machinery
the notebook uses (``check_against_reference`` with ``calls=``).
"""

from __future__ import annotations

import functools
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlcourse.algos import imitation
from rlcourse.exercises import check_against_reference
from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import lesson_06


@pytest.fixture(scope="module")
def expert():
    return imitation.load_expert(REPO_ROOT / "rlcourse" / "experts" / "Hopper-v5.pt", gym.make("Hopper-v5"))


@pytest.fixture(scope="module")
def expert_buffer(expert) -> imitation.ReplayBuffer:
    data = imitation.collect_trajectories(gym.make("Hopper-v5"), expert.policy, 400, 200, seed=0)
    buffer = imitation.ReplayBuffer()
    buffer.add(np.concatenate([t.observations for t in data]), np.concatenate([t.actions for t in data]))
    return buffer


def outcome(function, reference, cases, calls: int = 1) -> str:
    return check_against_reference(function, reference, cases, number="6.x", calls=calls).status


# ---- 6.1 collect_trajectories ------------------------------------------------------------------
class SmoothedActions:
    """A policy with memory (the lesson's): the mean of ``policy``'s action and the previous one; reset() forgets."""

    def __init__(self, policy):
        self.policy, self.previous = policy, None

    def reset(self) -> None:
        self.previous = None

    def __call__(self, observation):
        action = self.policy(observation)
        if self.previous is not None:
            action = 0.5 * (action + self.previous)
        self.previous = action
        return action


def shaky(observation):
    return np.tanh(observation[2:5] * 3.0) * 1.5  # past the bounds, falls soon


def collect_cases(expert) -> list[tuple]:
    hopper = gym.make("Hopper-v5")
    return [(hopper, expert.policy, 300, 100, 0), (hopper, shaky, 100, 1000, 1),
            (gym.make("Hopper-v5", max_episode_steps=40), SmoothedActions(expert.policy), 100, 1000, 2)]


def collect(env, policy, min_steps, max_episode_steps, seed=None, *, mistake: str | None = None):
    """collect_trajectories as a learner writes it, with one of the mistakes below (None: correct)."""
    low, high = env.action_space.low, env.action_space.high
    trajectories, total = [], 0
    while total < min_steps:
        if mistake != "never resets the policy" and hasattr(policy, "reset"):
            policy.reset()
        episode_seed = {"reseeds every episode": seed,
                        "seed + episode": None if seed is None else seed + len(trajectories)}.get(
            mistake, seed if not trajectories else None)
        observation, _ = env.reset(seed=episode_seed)
        observations, actions, rewards, forward = [], [], [], []
        terminated = False
        for _ in range(max_episode_steps):
            raw = policy(observation)
            action = raw if mistake == "no clipping" else np.clip(raw, low, high)
            observations.append(observation)
            actions.append(action)
            observation, reward, terminated, truncated, info = env.step(action)
            if mistake == "keeps the next observation":
                observations[-1] = observation
            if mistake == "a time limit counts as a fall":
                terminated = terminated or truncated
            rewards.append(reward)
            forward.append(info.get("reward_forward", 0.0))
            if terminated or truncated or (mistake == "cut the last episode at the budget"
                                           and total + len(rewards) >= min_steps):
                break
        reward_type = np.float32 if mistake == "float32 rewards" else np.float64
        trajectories.append(imitation.Trajectory(
            np.asarray(observations, dtype=np.float32), np.asarray(actions, dtype=np.float32),
            np.asarray(rewards, dtype=reward_type), np.asarray(forward, dtype=np.float64), bool(terminated)))
        total += len(rewards)
    return trajectories


COLLECT_MISTAKES = ["never resets the policy", "reseeds every episode", "seed + episode", "a time limit counts as a fall",
                    "no clipping", "keeps the next observation", "float32 rewards", "cut the last episode at the budget"]


@pytest.mark.parametrize("mistake", COLLECT_MISTAKES)
def test_the_collection_check_fails_a_wrong_collection(expert, mistake):
    wrong = functools.partial(collect, mistake=mistake)
    wrong.__name__ = "collect_trajectories"
    assert outcome(wrong, imitation.collect_trajectories, collect_cases(expert)) == "failed"


def test_the_collection_check_passes_correct_collections(expert):
    def with_run_episode(env, policy, min_steps, max_episode_steps, seed=None):
        trajectories = []
        while sum(map(len, trajectories)) < min_steps:
            trajectories.append(imitation.run_episode(env, policy, max_episode_steps, seed if not trajectories else None))
        return trajectories

    for correct in (imitation.collect_trajectories, collect, with_run_episode):
        assert outcome(correct, imitation.collect_trajectories, collect_cases(expert)) == "passed", correct


# ---- 6.2 sample ---------------------------------------------------------------------------------
def sample_cases(buffer: imitation.ReplayBuffer) -> list[tuple]:
    small = imitation.ReplayBuffer()  # 5 pairs, added in two parts
    small.add(buffer.observations[:2], buffer.actions[:2])
    small.add(buffer.observations[-3:], buffer.actions[-3:])
    return [(buffer, 1, np.random.default_rng(0)), (buffer, 7, np.random.default_rng(1)),
            (buffer, 100, np.random.default_rng(2)), (small, 8, np.random.default_rng(3))]


def off_by_one(buffer, batch_size, rng):
    index = rng.integers(0, len(buffer) - 1, size=batch_size)  # the last pair is never drawn
    return buffer.observations[index], buffer.actions[index]


def pairs_broken(buffer, batch_size, rng):
    return (buffer.observations[rng.integers(0, len(buffer), size=batch_size)],
            buffer.actions[rng.integers(0, len(buffer), size=batch_size)])


def without_replacement(buffer, batch_size, rng):
    index = rng.choice(len(buffer), size=batch_size, replace=False)
    return buffer.observations[index], buffer.actions[index]


def the_first_pairs(buffer, batch_size, rng):
    return buffer.observations[:batch_size], buffer.actions[:batch_size]


def as_float64(buffer, batch_size, rng):
    index = rng.integers(0, len(buffer), size=batch_size)
    return buffer.observations[index].astype(np.float64), buffer.actions[index].astype(np.float64)


@pytest.mark.parametrize("wrong", [off_by_one, pairs_broken, without_replacement, the_first_pairs, as_float64])
def test_the_sampling_check_fails_a_wrong_sampler(expert_buffer, wrong):
    assert outcome(wrong, imitation.ReplayBuffer.sample, sample_cases(expert_buffer)) == "failed"


def test_the_sampling_check_passes_correct_samplers(expert_buffer):
    def with_choice(buffer, batch_size, rng):
        index = rng.choice(len(buffer), size=batch_size)
        return buffer.observations[index], buffer.actions[index]

    def with_high_only(buffer, batch_size, rng):
        index = rng.integers(len(buffer), size=batch_size)
        return buffer.observations[index], buffer.actions[index]

    for correct in (imitation.ReplayBuffer.sample, with_choice, with_high_only):
        assert outcome(correct, imitation.ReplayBuffer.sample, sample_cases(expert_buffer)) == "passed", correct


# ---- 6.3 bc_update, three calls ----------------------------------------------------------------
def bc_cases(buffer: imitation.ReplayBuffer) -> list[dict]:
    cases = []
    for seed, batch_size in ((0, 32), (1, 7)):
        torch.manual_seed(seed)
        learner = imitation.MLPPolicy(11, 3)
        observations, actions = imitation.ReplayBuffer.sample(buffer, batch_size, np.random.default_rng(seed))
        cases.append(dict(policy=learner, optimizer=torch.optim.Adam(learner.parameters(), lr=1e-3),
                          observations=observations, actions=actions))
    return cases


def bc_through_numpy(policy, optimizer, observations, actions):
    predicted = torch.as_tensor(policy.policy(observations))  # CS285's trap: no gradient
    loss = torch.mean((predicted - torch.as_tensor(actions)) ** 2)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.item()


def bc_without_zero_grad(policy, optimizer, observations, actions):
    loss = torch.mean((policy(torch.as_tensor(observations)) - torch.as_tensor(actions)) ** 2)
    loss.backward()
    optimizer.step()
    return loss.item()


def bc_without_step(policy, optimizer, observations, actions):
    loss = torch.mean((policy(torch.as_tensor(observations)) - torch.as_tensor(actions)) ** 2)
    optimizer.zero_grad()
    loss.backward()
    return loss.item()


def bc_zero_grad_before_step(policy, optimizer, observations, actions):
    loss = torch.mean((policy(torch.as_tensor(observations)) - torch.as_tensor(actions)) ** 2)
    loss.backward()
    optimizer.zero_grad()  # clears the gradient it just computed
    optimizer.step()
    return loss.item()


def bc_summed_over_actions(policy, optimizer, observations, actions):
    loss = ((policy(torch.as_tensor(observations)) - torch.as_tensor(actions)) ** 2).sum(1).mean()
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.item()


def bc_broadcast(policy, optimizer, observations, actions):
    predicted = policy(torch.as_tensor(observations))[:, None, :]  # (B, 1, A) against (1, B, A)
    loss = torch.mean((predicted - torch.as_tensor(actions)[None, :, :]) ** 2)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.item()


@pytest.mark.parametrize("wrong", [bc_through_numpy, bc_without_zero_grad, bc_without_step, bc_zero_grad_before_step,
                                   bc_summed_over_actions, bc_broadcast])
def test_the_bc_update_check_fails_a_wrong_update_and_names_the_learners_function(expert_buffer, wrong):
    result = check_against_reference(wrong, imitation.bc_update, bc_cases(expert_buffer), number="6.3", calls=3)
    assert result.status == "failed" and f"`{wrong.__name__}`" in result.message


def test_a_missing_zero_grad_shows_only_from_the_second_call(expert_buffer):
    assert outcome(bc_without_zero_grad, imitation.bc_update, bc_cases(expert_buffer), calls=1) == "passed"
    assert outcome(bc_without_zero_grad, imitation.bc_update, bc_cases(expert_buffer), calls=3) == "failed"


def test_the_bc_update_check_passes_correct_updates(expert_buffer):
    def with_mse_loss(policy, optimizer, observations, actions):
        optimizer.zero_grad(set_to_none=True)
        loss = torch.nn.functional.mse_loss(policy(torch.from_numpy(observations)), torch.from_numpy(actions))
        loss.backward()
        optimizer.step()
        return loss.item()

    for correct in (imitation.bc_update, with_mse_loss):
        assert outcome(correct, imitation.bc_update, bc_cases(expert_buffer), calls=3) == "passed", correct


# ---- 6.4 relabel_and_aggregate -------------------------------------------------------------------
def relabel_cases(expert, buffer: imitation.ReplayBuffer) -> list[tuple]:
    hopper = gym.make("Hopper-v5")
    rollouts = imitation.collect_trajectories(hopper, shaky, 50, 1000, seed=3)
    return [(imitation.ReplayBuffer(), rollouts, expert.policy, hopper.action_space),
            (buffer, rollouts, expert.policy, hopper.action_space),
            (buffer, rollouts, lambda states: 3.0 * np.tanh(states[:, :3]), hopper.action_space)]


def labels_as_acted(buffer, trajectories, expert, action_space):
    states = np.concatenate([t.observations for t in trajectories])
    buffer.add(states, np.concatenate([t.actions for t in trajectories]))  # the learner's own actions
    return buffer


def unclipped_labels(buffer, trajectories, expert, action_space):
    states = np.concatenate([t.observations for t in trajectories])
    buffer.add(states, expert(states))
    return buffer


def only_the_newest(buffer, trajectories, expert, action_space):
    states = np.concatenate([t.observations for t in trajectories])
    fresh = imitation.ReplayBuffer()
    fresh.add(states, imitation.relabel(states, expert, action_space))
    return fresh


def only_the_last_episode(buffer, trajectories, expert, action_space):
    states = trajectories[-1].observations
    buffer.add(states, imitation.relabel(states, expert, action_space))
    return buffer


def labels_one_step_late(buffer, trajectories, expert, action_space):
    states = np.concatenate([t.observations for t in trajectories])
    labels = imitation.relabel(states, expert, action_space)
    buffer.add(states[:-1], labels[1:])  # each state gets the next state's label
    return buffer


@pytest.mark.parametrize("wrong", [labels_as_acted, unclipped_labels, only_the_newest,
                                   only_the_last_episode, labels_one_step_late])
def test_the_relabelling_check_fails_a_wrong_relabelling(expert, expert_buffer, wrong):
    assert outcome(wrong, imitation.relabel_and_aggregate, relabel_cases(expert, expert_buffer)) == "failed"


def test_the_relabelling_check_passes_correct_relabellings(expert, expert_buffer):
    def episode_by_episode(buffer, trajectories, expert, action_space):
        for trajectory in trajectories:
            labels = np.clip(expert(trajectory.observations), action_space.low, action_space.high)
            buffer.add(trajectory.observations, labels.astype(np.float32))
        return buffer

    for correct in (imitation.relabel_and_aggregate, episode_by_episode):
        assert outcome(correct, imitation.relabel_and_aggregate, relabel_cases(expert, expert_buffer)) == "passed"


# ---- 6.5 dagger_iteration, two calls -----------------------------------------------------------
def iteration_cases(expert, buffer: imitation.ReplayBuffer) -> list[dict]:
    cases = []
    for seed, roll_out in ((0, True), (1, True), (2, False)):
        torch.manual_seed(seed)
        learner = imitation.MLPPolicy(11, 3)
        learner.fit_normalization(buffer.observations)
        part = imitation.ReplayBuffer()
        part.add(buffer.observations[:150], buffer.actions[:150])
        config = imitation.ImitationConfig(train_steps_per_iteration=5, batch_size=16, dagger_steps=60,
                                           episode_length=40)
        cases.append(dict(policy=learner, optimizer=torch.optim.Adam(learner.parameters(), lr=1e-3), buffer=part,
                          env=gym.make("Hopper-v5"), expert=expert.policy, rng=np.random.default_rng(seed),
                          config=config, functions=imitation.ImitationFunctions(), roll_out=roll_out))
    return cases


def train(policy, optimizer, buffer, rng, config, functions) -> float:
    loss = float("nan")
    for _ in range(config.train_steps_per_iteration):
        loss = functions.bc_update(policy, optimizer, *functions.sample(buffer, config.batch_size, rng))
    return loss


def roll_out_and_aggregate(policy, buffer, env, expert, rng, config, functions) -> int:
    visited = functions.collect_trajectories(env, policy.policy, config.dagger_steps, config.episode_length,
                                             int(rng.integers(2**31)))
    functions.relabel_and_aggregate(buffer, visited, expert, env.action_space)
    return sum(len(t) for t in visited)


def trains_before_rolling_out(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    loss = train(policy, optimizer, buffer, rng, config, functions)
    steps = roll_out_and_aggregate(policy, buffer, env, expert, rng, config, functions) if roll_out else 0
    return imitation.IterationResult(loss, steps)


def trains_on_the_newest_data_only(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps, data = 0, buffer
    if roll_out:
        data = imitation.ReplayBuffer()
        steps = roll_out_and_aggregate(policy, data, env, expert, rng, config, functions)
    return imitation.IterationResult(train(policy, optimizer, data, rng, config, functions), steps)


def rolls_out_the_expert(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps = 0
    if roll_out:
        visited = functions.collect_trajectories(env, expert, config.dagger_steps, config.episode_length,
                                                 int(rng.integers(2**31)))
        functions.relabel_and_aggregate(buffer, visited, expert, env.action_space)
        steps = sum(len(t) for t in visited)
    return imitation.IterationResult(train(policy, optimizer, buffer, rng, config, functions), steps)


def keeps_the_learners_actions(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps = 0
    if roll_out:
        visited = functions.collect_trajectories(env, policy.policy, config.dagger_steps, config.episode_length,
                                                 int(rng.integers(2**31)))
        buffer.add(np.concatenate([t.observations for t in visited]), np.concatenate([t.actions for t in visited]))
        steps = sum(len(t) for t in visited)
    return imitation.IterationResult(train(policy, optimizer, buffer, rng, config, functions), steps)


def always_rolls_out(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps = roll_out_and_aggregate(policy, buffer, env, expert, rng, config, functions)
    return imitation.IterationResult(train(policy, optimizer, buffer, rng, config, functions), steps)


def no_fresh_seed(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps = 0
    if roll_out:
        visited = functions.collect_trajectories(env, policy.policy, config.dagger_steps, config.episode_length)
        functions.relabel_and_aggregate(buffer, visited, expert, env.action_space)
        steps = sum(len(t) for t in visited)
    return imitation.IterationResult(train(policy, optimizer, buffer, rng, config, functions), steps)


def a_fresh_network_each_iteration(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps = roll_out_and_aggregate(policy, buffer, env, expert, rng, config, functions) if roll_out else 0
    for layer in policy.net:
        if isinstance(layer, torch.nn.Linear):
            layer.reset_parameters()
    return imitation.IterationResult(train(policy, optimizer, buffer, rng, config, functions), steps)


def a_plain_tuple(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
    steps = roll_out_and_aggregate(policy, buffer, env, expert, rng, config, functions) if roll_out else 0
    return train(policy, optimizer, buffer, rng, config, functions), steps


@pytest.mark.parametrize("wrong", [trains_before_rolling_out, trains_on_the_newest_data_only, rolls_out_the_expert,
                                   keeps_the_learners_actions, always_rolls_out, no_fresh_seed,
                                   a_fresh_network_each_iteration, a_plain_tuple])
def test_the_iteration_check_fails_a_wrong_loop(expert, expert_buffer, wrong):
    result = check_against_reference(wrong, imitation.dagger_iteration, iteration_cases(expert, expert_buffer),
                                     number="6.5", calls=2)
    assert result.status == "failed" and f"`{wrong.__name__}`" in result.message


def test_the_iteration_check_passes_correct_loops(expert, expert_buffer):
    def counting_the_buffer(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
        before = len(buffer)
        if roll_out:
            seed = int(rng.integers(2**31))
            trajectories = functions.collect_trajectories(env, policy.policy, config.dagger_steps,
                                                          config.episode_length, seed)
            buffer = functions.relabel_and_aggregate(buffer, trajectories, expert, env.action_space)
        loss = train(policy, optimizer, buffer, rng, config, functions)
        return imitation.IterationResult(loss=loss, env_steps=len(buffer) - before)

    for correct in (imitation.dagger_iteration, counting_the_buffer):
        assert outcome(correct, imitation.dagger_iteration, iteration_cases(expert, expert_buffer), calls=2) == "passed"


def test_the_iteration_check_says_what_differs(expert, expert_buffer):
    result = check_against_reference(trains_on_the_newest_data_only, imitation.dagger_iteration,
                                     iteration_cases(expert, expert_buffer), number="6.5", calls=2)
    assert "after 2 calls" in result.message, result.message


# ---- 6.6 find the bug: dagger_iteration_to_fix ----------------------------------------------------
def fix_cases(expert, buffer: imitation.ReplayBuffer) -> list[dict]:
    """The lesson's check cases: section 7's small DAgger states, and one whose expert acts past the bounds."""
    cases = iteration_cases(expert, buffer)
    beyond_bounds = iteration_cases(expert, buffer)[0]
    beyond_bounds.update(rng=np.random.default_rng(3), expert=lambda states: 3.0 * np.tanh(states[:, :3]))
    return [*cases, beyond_bounds]


def exercise_cell(folder: str) -> str:
    """The source of exercise 6.6's cell in ``folder``/06_bc_dagger.ipynb."""
    notebook = json.loads((REPO_ROOT / folder / "06_bc_dagger.ipynb").read_text())
    (source,) = ["".join(cell["source"]) for cell in notebook["cells"]
                 if cell["cell_type"] == "code" and "def dagger_iteration_to_fix(" in "".join(cell["source"])]
    return source


PLANTED_LINE = "labels = imitation.relabel(states, policy.policy, env.action_space)"


def learner_function(source: str):
    """Exercise 6.6 as the notebook defines it from ``source`` (the decorator included)."""
    import rlcourse

    namespace = {"rlcourse": rlcourse, "imitation": imitation, "np": np, "torch": torch, "gym": gym}
    exec(compile(source, "exercise 6.6", "exec"), namespace)  # noqa: S102 (our own notebook)
    return namespace["dagger_iteration_to_fix"]


def shipped_with(replacements: list[tuple[str, str]]):
    """The learner's shipped code with each ``(old, new)`` of ``replacements`` made (an attempted fix)."""
    source = exercise_cell("notebooks")
    for old, new in replacements:
        assert source.count(old) == 1, old
        source = source.replace(old, new)
    return learner_function(source)


def fix_outcome(function, expert, buffer, monkeypatch) -> str:
    from rlcourse.exercises import check_fix

    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)
    return check_fix(function, fix_cases(expert, buffer), planted=lesson_06.planted_dagger_iteration, calls=2).status


def test_the_planted_function_behaves_as_the_learners_shipped_code(expert, expert_buffer):
    source = exercise_cell("notebooks")
    assert PLANTED_LINE in source and "BUG" not in source and "FIX" not in source
    result = check_against_reference(learner_function(source), lesson_06.planted_dagger_iteration,
                                     fix_cases(expert, expert_buffer), number="6.6", calls=2)
    assert result.passed, result.message


def test_the_cases_tell_the_planted_code_from_the_reference(expert, expert_buffer):
    result = check_against_reference(lesson_06.planted_dagger_iteration, imitation.dagger_iteration,
                                     fix_cases(expert, expert_buffer), number="6.6", calls=2)
    assert result.status == "failed"


def test_the_shipped_code_is_not_done_and_the_solution_passes(expert, expert_buffer, monkeypatch):
    assert fix_outcome(learner_function(exercise_cell("notebooks")), expert, expert_buffer, monkeypatch) == "not done"
    assert fix_outcome(learner_function(exercise_cell("solutions")), expert, expert_buffer, monkeypatch) == "passed"
    assert fix_outcome(shipped_with([("policy.policy, env.action_space)", "expert, env.action_space)")]),
                       expert, expert_buffer, monkeypatch) == "passed"


WRONG_FIXES = {  # name: the (shipped text, attempted fix) replacements
    # the expert asked, its actions not clipped to the bounds the env carries out
    "unclipped": [(PLANTED_LINE, "labels = expert(states)")],
    # the expert's labels added, but the learner's own pairs kept as well
    "keeps both": [("buffer.add(states, labels)",
                    "buffer.add(states, labels)\n        buffer.add(states, imitation.relabel(states, expert, "
                    "env.action_space))")],
    # overcorrects: the expert drives the rollouts too, so DAgger becomes BC on more expert data
    "the expert drives": [("policy.policy, config.dagger_steps", "expert, config.dagger_steps"),
                          ("policy.policy, env.action_space)", "expert, env.action_space)")],
    # a fix of the wrong line: the learner drives and labels as before, the seed is no longer fresh
    "the wrong line": [("seed = int(rng.integers(2**31))", "seed = None")],
}


@pytest.mark.parametrize("name", WRONG_FIXES)
def test_a_wrong_fix_fails(expert, expert_buffer, monkeypatch, name):
    assert fix_outcome(shipped_with(WRONG_FIXES[name]), expert, expert_buffer, monkeypatch) == "failed"
