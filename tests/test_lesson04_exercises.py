"""Lesson 04's exercise checks against realistic wrong answers (each must fail) and correct variants (must pass).

Each wrong answer is the solution's cell with a line or two changed; the check is the notebook's own cell.
"""

import pytest
from lesson_checks import LessonCells  # tests/ is on the path under pytest

L = 12 * " "  # the indentation of the update's inner loop


@pytest.fixture(scope="module")
def lesson():
    return LessonCells("04_ppo_navigation", setup=("cell-01",))


REWARD_WRONG = {
    "goal paid on a collision too": [('"goal": goal_reward if reached_goal and not collision else 0.0',
                                      '"goal": goal_reward if reached_goal else 0.0')],
    "proximity not capped at 1 (contact)": [("min(max(1.0 - obstacle_clearance / safety_margin, 0.0), 1.0)",
                                              "max(1.0 - obstacle_clearance / safety_margin, 0.0)")],
    "proximity not floored at 0 (far away)": [("min(max(1.0 - obstacle_clearance / safety_margin, 0.0), 1.0)",
                                                "min(1.0 - obstacle_clearance / safety_margin, 1.0)")],
    "progress with its sign flipped": [("(previous_goal_distance - goal_distance)", "(goal_distance - previous_goal_distance)")],
    "collision reward only without the goal": [('"collision": collision_reward if collision else 0.0',
                                                '"collision": collision_reward if collision and not reached_goal else 0.0')],
}


@pytest.mark.parametrize("wrong", REWARD_WRONG, ids=list(REWARD_WRONG))
def test_the_reward_check_fails_wrong_rewards(lesson, wrong):
    assert not lesson.check_passes("cell-08", "cell-09", REWARD_WRONG[wrong])


GAE_WRONG = {
    "the recursion runs on past a time limit": [("continues = not_terminal * (1.0 - np.asarray(truncated, dtype=np.float64))",
                                                 "continues = not_terminal")],
    "a time limit treated as a death (terminated or truncated)": [
        ("not_terminal = 1.0 - np.asarray(terminated, dtype=np.float64)",
         "not_terminal = 1.0 - np.asarray(np.logical_or(terminated, truncated), dtype=np.float64)")],
    "terminated steps still bootstrap": [("delta = rewards[t] + gamma * not_terminal[t] * next_values[t] - values[t]",
                                          "delta = rewards[t] + gamma * next_values[t] - values[t]")],
    "lambda left out of the recursion": [("running = delta + gamma * lam * continues[t] * running",
                                          "running = delta + gamma * continues[t] * running")],
    "forwards in time": [("for t in reversed(range(len(rewards))):", "for t in range(len(rewards)):")],
    "float32 advantages": [("advantages = np.zeros_like(rewards)", "advantages = np.zeros_like(rewards, dtype=np.float32)")],
}


@pytest.mark.parametrize("wrong", GAE_WRONG, ids=list(GAE_WRONG))
def test_the_gae_check_fails_wrong_estimators(lesson, wrong):
    assert not lesson.check_passes("cell-15", "cell-16", GAE_WRONG[wrong])


SURROGATE_WRONG = {
    "max instead of min": [("-torch.min(ratio * advantages, clipped * advantages)", "-torch.max(ratio * advantages, clipped * advantages)")],
    "no clipping": [("-torch.min(ratio * advantages, clipped * advantages)", "-(ratio * advantages)")],
    "the ratio inverted": [("torch.exp(new_log_prob - old_log_prob)", "torch.exp(old_log_prob - new_log_prob)")],
    "new log-probabilities detached": [("torch.exp(new_log_prob - old_log_prob)", "torch.exp(new_log_prob.detach() - old_log_prob)")],
    "through numpy": [("ratio = torch.exp(new_log_prob - old_log_prob)",
                       "ratio = torch.as_tensor(np.exp((new_log_prob - old_log_prob).detach().numpy()))")],
    "the sign flipped": [("return -torch.min(", "return torch.min(")],
    "a float through .item()": [("clipped * advantages).mean()", "clipped * advantages).mean().item()")],
}


@pytest.mark.parametrize("wrong", SURROGATE_WRONG, ids=list(SURROGATE_WRONG))
def test_the_surrogate_check_fails_wrong_losses(lesson, wrong):
    assert not lesson.check_passes("cell-18", "cell-19", SURROGATE_WRONG[wrong])


VALUE_WRONG = {
    "no one half": [("return 0.5 * torch.max(", "return torch.max(")],
    "min instead of max": [("torch.max(unclipped, (clipped - returns) ** 2)", "torch.min(unclipped, (clipped - returns) ** 2)")],
    "clipped around the returns": [("clipped = old_values + torch.clamp(new_values - old_values, -clip_coef, clip_coef)",
                                    "clipped = returns + torch.clamp(new_values - returns, -clip_coef, clip_coef)")],
    "clip_coef ignored": [("if clip_coef is None:", "if True:")],
    "a float through .item()": [("return 0.5 * torch.max(unclipped, (clipped - returns) ** 2).mean()",
                                 "return 0.5 * torch.max(unclipped, (clipped - returns) ** 2).mean().item()")],
    "the new values detached": [("unclipped = (new_values - returns) ** 2", "new_values = new_values.detach()\n    unclipped = (new_values - returns) ** 2")],
}


@pytest.mark.parametrize("wrong", VALUE_WRONG, ids=list(VALUE_WRONG))
def test_the_value_loss_check_fails_wrong_losses(lesson, wrong):
    assert not lesson.check_passes("cell-21", "cell-22", VALUE_WRONG[wrong], before=("cell-18", "cell-19"))  # its generator


# ---- exercise 4.5, the update ------------------------------------------------------------
LOSSES = ("cell-18", "cell-21")  # the update's default losses are the notebook's exercises
UPDATE_WRONG = {
    "no advantage normalisation": [("if config.normalize_advantages and len(idx) > 1:", "if False:")],
    "advantages normalised over the whole batch, not per minibatch": [(
        f"advantages = batch.advantages[idx]\n{L}if config.normalize_advantages and len(idx) > 1:\n"
        f"{L}    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)",
        f"advantages = batch.advantages\n{L}if config.normalize_advantages:\n"
        f"{L}    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)\n{L}advantages = advantages[idx]")],
    "no gradient clipping": [("torch.nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)", "pass")],
    "the entropy bonus with the wrong sign": [("pg_loss - config.ent_coef * entropy", "pg_loss + config.ent_coef * entropy")],
    "no shuffling": [("order = generator.permutation(size)", "order = np.arange(size)")],
    "shuffled once, not every epoch": [
        ("    for _ in range(config.update_epochs):\n        order = generator.permutation(size)",
         "    order = generator.permutation(size)\n    for _ in range(config.update_epochs):")],
    "optimizer.step before backward": [(f"loss.backward()\n{L}torch.nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)\n{L}optimizer.step()",
                                        f"optimizer.step()\n{L}loss.backward()\n{L}torch.nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)")],
    "no zero_grad: gradients pile up": [(f"optimizer.zero_grad()\n{L}", "")],
    "the new log-probabilities detached": [("new_log_prob = dist.log_prob(batch.actions[idx]).sum(-1)",
                                            "new_log_prob = dist.log_prob(batch.actions[idx]).sum(-1).detach()")],
    "the entropy averaged over the action's entries": [("entropy = dist.entropy().sum(-1).mean()", "entropy = dist.entropy().mean()")],
    "vf_coef left out": [("+ config.vf_coef * v_loss", "+ v_loss")],
    "the value loss never clipped": [("config.clip_coef if config.clip_value_loss else None", "None")],
    "approx_kl over all epochs": [('stats["approx_kl"] = kls', 'stats["approx_kl"] += kls')],
    "no early stop at target_kl": [("if config.target_kl is not None and np.mean(kls) > config.target_kl:\n            break", "")],
    "a torch shuffle instead of the generator's": [("order = generator.permutation(size)", "order = torch.randperm(size).numpy()")],
    # issue 41: no case had a remainder, so an update that trains on the short last minibatch too passed
    "the short last minibatch kept": [("for start in range(0, size - minibatch + 1, minibatch):",
                                       "for start in range(0, size, minibatch):")],
    "split into num_minibatches parts of unequal size": [(
        f"for start in range(0, size - minibatch + 1, minibatch):\n{L}idx = torch.as_tensor(order[start:start + minibatch])",
        f"for part in np.array_split(order, config.num_minibatches):\n{L}idx = torch.as_tensor(part)")],
}


@pytest.mark.parametrize("wrong", UPDATE_WRONG, ids=list(UPDATE_WRONG))
def test_the_update_check_fails_wrong_updates(lesson, wrong):
    assert not lesson.check_passes("ppo-update", "ppo-update-check", UPDATE_WRONG[wrong], before=LOSSES)


UPDATE_RIGHT = {
    "the solution": [],
    "the loss summed in another order": [("loss = pg_loss - config.ent_coef * entropy + config.vf_coef * v_loss",
                                          "loss = config.vf_coef * v_loss + pg_loss - config.ent_coef * entropy")],
    "zero_grad(set_to_none=False)": [("optimizer.zero_grad()", "optimizer.zero_grad(set_to_none=False)")],
    "the clip fraction as two comparisons": [(
        '((log_ratio.exp() - 1).abs() > config.clip_coef).float().mean().item()',
        '((log_ratio.exp() < 1 - config.clip_coef) | (log_ratio.exp() > 1 + config.clip_coef)).float().mean().item()')],
    "the KL from the ratio": [("kls.append(((log_ratio.exp() - 1) - log_ratio).mean().item())",
                               "ratio = torch.exp(new_log_prob - batch.log_probs[idx])\n"
                               f"{L}    kls.append((ratio - 1 - torch.log(ratio)).mean().item())")],
}


@pytest.mark.parametrize("right", UPDATE_RIGHT, ids=list(UPDATE_RIGHT))
def test_the_update_check_passes_correct_updates(lesson, right):
    assert lesson.check_passes("ppo-update", "ppo-update-check", UPDATE_RIGHT[right], before=LOSSES)
