import gymnasium as gym
import numpy as np
import pytest

import rlcourse
from rlcourse.evaluation import ActionSpaceError, as_valid_action, evaluate


class CoinEnv(gym.Env):
    """A two-step env that reports success when the action matched a hidden coin."""

    observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.coin = int(self.np_random.integers(2))
        self.t = 0
        return np.array([self.coin, 0], np.float32), {}

    def step(self, action):
        self.t += 1
        reward = float(action == self.coin)
        done = self.t == 2
        return np.array([self.coin, self.t / 2], np.float32), reward, done, False, {"is_success": reward == 1.0}


def test_evaluate_reports_mean_std_lengths_and_success():
    result = rlcourse.evaluate(CoinEnv(), lambda obs: int(obs[0]), episodes=5, seed=0)
    assert result.mean_return == 2.0 and result.std_return == 0.0
    assert result.lengths == [2] * 5
    assert result.success_rate == 1.0
    wrong = rlcourse.evaluate(CoinEnv(), lambda obs: 1 - int(obs[0]), episodes=5, seed=0)
    assert wrong.mean_return == 0.0 and wrong.success_rate == 0.0


def test_evaluate_is_repeatable_for_a_seed():
    env = gym.make("InvertedPendulum-v5")
    policy = lambda obs: np.clip([obs @ np.array([0.5, 2.0, 0.2, 0.3])], -3, 3)  # noqa: E731
    a = rlcourse.evaluate(env, policy, episodes=3, seed=4)
    b = rlcourse.evaluate(env, policy, episodes=3, seed=4)
    assert a.returns == b.returns
    assert a.success_rate is None  # this env reports no success


def test_wrong_action_shape_is_a_clear_error():
    env = gym.make("InvertedPendulum-v5")
    with pytest.raises(ActionSpaceError, match=r"shape \(2,\).*expects shape \(1,\)"):
        rlcourse.evaluate(env, lambda obs: np.zeros(2), episodes=1)


def test_a_float_for_a_discrete_space_is_a_clear_error():
    with pytest.raises(ActionSpaceError, match="return one integer in \\[0, 1\\]"):
        as_valid_action(gym.spaces.Discrete(2), 0.7)
    with pytest.raises(ActionSpaceError, match="outside"):
        as_valid_action(gym.spaces.Discrete(2), 5)


def test_torch_and_numpy_outputs_are_accepted():
    import torch

    assert as_valid_action(gym.spaces.Discrete(3), torch.tensor(2)) == 2
    assert as_valid_action(gym.spaces.Discrete(3), np.int64(1)) == 1
    box = gym.spaces.Box(-1, 1, (2,), np.float32)
    assert as_valid_action(box, torch.tensor([0.1, 0.2])).dtype == np.float32
    with pytest.raises(ActionSpaceError, match="non-finite"):
        as_valid_action(box, [np.nan, 0.0])


def test_zero_episodes_is_refused():
    with pytest.raises(ValueError, match="at least 1"):
        rlcourse.evaluate(CoinEnv(), lambda obs: 0, episodes=0)


def test_a_policy_with_memory_is_reset_at_every_episode():
    class CountingPolicy:
        def __init__(self):
            self.resets = 0

        def reset(self):
            self.resets += 1

        def __call__(self, obs):
            return 0

    policy = CountingPolicy()
    rlcourse.evaluate(CoinEnv(), policy, episodes=3)
    assert policy.resets == 3


def steer_to_goal(obs):
    """Drive toward the goal's bearing (obs 37, 38 of DiffDriveNav): (N, 41) or (41,) -> actions."""
    obs = np.asarray(obs)
    return np.stack([obs[..., 37], 2 * obs[..., 38]], axis=-1).astype(np.float32)


def test_evaluate_vector_env_counts_the_same_episodes_as_evaluate():
    from rlcourse.envs.diff_drive_nav import DiffDriveNavEnv, DiffDriveNavVectorEnv
    from rlcourse.evaluation import evaluate_vector_env

    single = evaluate(DiffDriveNavEnv(), steer_to_goal, episodes=4, seed=30)
    batched = evaluate_vector_env(DiffDriveNavVectorEnv(4), steer_to_goal, episodes=4, seed=30)
    assert batched.returns == pytest.approx(single.returns)
    assert batched.lengths == single.lengths
    assert batched.successes == single.successes
    assert len(batched.collisions) == 4 and batched.collision_rate is not None
    more = evaluate_vector_env(DiffDriveNavVectorEnv(4), steer_to_goal, episodes=10, seed=30)
    assert len(more.returns) == 10 and more.returns[0] == pytest.approx(single.returns[0])
    with pytest.raises(ValueError, match="same-step"):
        evaluate_vector_env(gym.vector.SyncVectorEnv([DiffDriveNavEnv]), steer_to_goal, episodes=1)


# ---- time to target ---------------------------------------------------------------------------
from rlcourse.evaluation import time_to_target  # noqa: E402


def test_time_to_target_is_the_first_evaluation_that_met_it_and_equal_meets_it():
    result = time_to_target([10, 20, 30, 40], [1.0, 2.0, 3.0, 4.0], [-3.0, 0.0, -1.0, 2.0], 0.0, name="eval_return")
    assert (result.time_s, result.env_steps) == (2.0, 20)
    assert result.record_fields() == {"target": "eval_return >= 0", "time_to_target_s": 2.0, "env_steps_to_target": 20}
    lower = time_to_target([10, 20], [1.0, 2.0], [0.5, 0.05], 0.05, higher_is_better=False, name="error_m")
    assert lower.env_steps == 20 and lower.target == "error_m <= 0.05"
    never = time_to_target([10], [1.0], [float("nan")], 0.0)
    assert not never.reached and never.record_fields() == {"target": "score >= 0"}
    assert "not reached in 1 evaluations" in str(never)
    with pytest.raises(ValueError, match="one env-step count"):
        time_to_target([1, 2], [1.0], [1.0], 0.0)


def test_time_to_target_pools_a_rate_over_enough_episodes():
    steps, seconds = [1, 2, 3, 4, 5], [10.0, 20.0, 30.0, 40.0, 50.0]
    rates = [1.0, 0.5, float("nan"), 0.9, 1.0]  # a lucky first update of 2 episodes, one where none ended
    counts = [2, 10, 0, 10, 20]
    assert time_to_target(steps, seconds, rates, 0.9).env_steps == 1  # unpooled: two early episodes meet it
    pooled = time_to_target(steps, seconds, rates, 0.9, counts=counts, min_count=10, name="training success")
    # rows pooled: 1 has 2 episodes (NaN), 2: 0.5 over 10, 3: 0.5 (row 2, as row 3 has none), 4: 0.9, so step 4
    assert pooled.env_steps == 4 and pooled.target == "training success (pooled over at least 10 episodes) >= 0.9"
    # over at least 25: row 4 has only 22 episodes behind it (NaN), row 5 pools rows 4-5 (9 + 20 of 30 = 0.967)
    assert time_to_target(steps, seconds, rates, 0.9, counts=counts, min_count=25).env_steps == 5
    with pytest.raises(ValueError, match="one episode count per score"):
        time_to_target(steps, seconds, rates, 0.9, counts=[1], min_count=1)
    with pytest.raises(ValueError, match="min_count"):
        time_to_target(steps, seconds, rates, 0.9, counts=counts, min_count=0)
