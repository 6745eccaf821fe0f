"""Lesson 02's exercise checks against realistic wrong answers (each must fail) and correct variants (must pass).

Each wrong answer is the solution notebook's exercise cell with a line or a few changed; the check is the
notebook's own check cell (tests/lesson_checks.py runs both).
"""

import pytest
from lesson_checks import LessonCells, every  # tests/ is on the path under pytest

EXERCISES = {  # exercise cell, its check cell, cells the exercise needs first
    "epsilon": ("lesson02-epsilon", "lesson02-epsilon-check", ()),
    "greedy": ("lesson02-greedy", "lesson02-greedy-check", ()),
    "epsilon_greedy": ("lesson02-greedy", "lesson02-greedy-check", ()),  # the same cells: the check checks both
    "target": ("lesson02-target", "lesson02-target-check", ()),
    "huber": ("lesson02-huber", "lesson02-huber-check", ()),
    "double_target": ("lesson02-double", "lesson02-double-check", ("lesson02-greedy",)),
    "update": ("lesson02-update", "lesson02-update-check", ("lesson02-greedy", "lesson02-target", "lesson02-huber",
                                                           "lesson02-double")),
    "loop": ("lesson02-loop", "lesson02-loop-check", ()),
}


@pytest.fixture(scope="module")
def lesson():
    return LessonCells("02_dqn_pong", setup=("lesson02-setup", "lesson02-budgets", "lesson02-env"))


def passes(lesson, exercise: str, replacements) -> bool:
    cell, check, before = EXERCISES[exercise]
    return lesson.check_passes(cell, check, replacements, before=before)


@pytest.mark.parametrize("exercise", EXERCISES)
def test_the_solution_passes_its_check(lesson, exercise):
    assert passes(lesson, exercise, ())


FRACTION = "    fraction = min(env_steps / decay_steps, 1.0)\n"
LINEAR = "    return start + fraction * (end - start)"
EPSILON_WRONG = {
    "no clamp: it falls on past end": [(FRACTION, "    fraction = env_steps / decay_steps\n")],
    "integer division: start until decay_steps, then end": [(FRACTION, "    fraction = min(env_steps // decay_steps, 1.0)\n")],
    "start and end swapped": [(LINEAR, "    return end + fraction * (start - end)")],
    "geometric instead of linear": [(LINEAR, "    return start * (end / start) ** fraction")],
    "clamped with max, as if every schedule fell": [(LINEAR, "    return max(end, start + fraction * (end - start))")],
    "one step too many": [(FRACTION, "    fraction = min(env_steps / (decay_steps + 1), 1.0)\n")],
}
EPSILON_RIGHT = {
    "np.interp": [(FRACTION + LINEAR, "    return float(np.interp(env_steps, [0, decay_steps], [start, end]))")],
    "the end first": [(FRACTION + LINEAR, "    if env_steps >= decay_steps:\n        return end\n"
                                          "    return start + (end - start) * env_steps / decay_steps")],
}

GREEDY = "    return q_values.argmax(dim=-1)"
GREEDY_WRONG = {
    "the smallest value": [(GREEDY, "    return q_values.argmin(dim=-1)")],
    "the argmax over the rows": [(GREEDY, "    return q_values.argmax(dim=0)")],
    "(B, 1) instead of (B,)": [(GREEDY, "    return q_values.argmax(dim=-1, keepdim=True)")],
    "the largest value instead of its index": [(GREEDY, "    return q_values.max(dim=-1).values")],
}
GREEDY_RIGHT = {
    "torch.max's indices": [(GREEDY, "    return torch.max(q_values, dim=1).indices")],
}

EXPLORE = "    explore = torch.rand(batch, generator=generator) < epsilon\n"
RANDOM = "    random_actions = torch.randint(num_actions, (batch,), generator=generator)\n"
PICK = "    return torch.where(explore, random_actions, greedy_actions(q_values))"
EPSILON_GREEDY_WRONG = {
    "explores with probability 1 - epsilon": [(EXPLORE, "    explore = torch.rand(batch, generator=generator) > epsilon\n")],
    "the random action is never the greedy one": [
        (RANDOM, "    random_actions = (greedy_actions(q_values) + torch.randint(1, num_actions, (batch,), "
                 "generator=generator)) % num_actions\n")],
    "never the last action when exploring": [
        (RANDOM, "    random_actions = torch.randint(num_actions - 1, (batch,), generator=generator)\n")],
    "its own generator, seeded afresh at every call": [
        (EXPLORE, "    explore = torch.rand(batch, generator=torch.Generator().manual_seed(0)) < epsilon\n")],
    "the greedy actions over the rows": [(PICK, "    return torch.where(explore, random_actions, q_values.argmax(dim=0))")],
    "the random actions as floats": [
        (RANDOM, "    random_actions = (torch.rand(batch, generator=generator) * num_actions).floor()\n")],
}
EPSILON_GREEDY_RIGHT = {
    "a sampler over the epsilon-greedy probabilities": [
        (EXPLORE + RANDOM + PICK,
         "    probabilities = torch.full((batch, num_actions), epsilon / num_actions)\n"
         "    probabilities[torch.arange(batch), greedy_actions(q_values)] += 1 - epsilon\n"
         "    return torch.multinomial(probabilities, 1, generator=generator).squeeze(1)")],
    "a loop over the rows": [
        (EXPLORE + RANDOM + PICK,
         "    actions = greedy_actions(q_values).clone()\n"
         "    for row in range(batch):\n"
         "        if torch.rand(1, generator=generator).item() < epsilon:\n"
         "            actions[row] = torch.randint(num_actions, (1,), generator=generator)[0]\n"
         "    return actions")],
}

TARGET = "    return rewards + gamma * (1.0 - terminated) * next_q_values.max(dim=1).values"
TARGET_WRONG = {
    "no terminal mask": [(TARGET, "    return rewards + gamma * next_q_values.max(dim=1).values")],
    "the mask inverted": [(TARGET, "    return rewards + gamma * terminated * next_q_values.max(dim=1).values")],
    "the mean over actions, not the max": [(TARGET, "    return rewards + gamma * (1.0 - terminated) * next_q_values.mean(dim=1)")],
    "the reward discounted too": [(TARGET, "    return gamma * (rewards + (1.0 - terminated) * next_q_values.max(dim=1).values)")],
    "the mask on the reward too": [(TARGET, "    return (1.0 - terminated) * (rewards + gamma * next_q_values.max(dim=1).values)")],
    "(B, 1) maxima broadcast to (B, B)": [(".max(dim=1).values", ".max(dim=1, keepdim=True).values")],
    "the max over the batch": [(".max(dim=1).values", ".max(dim=0).values")],
}
TARGET_RIGHT = {
    "torch.where on the mask": [(TARGET, "    return torch.where(terminated.bool(), rewards, "
                                         "rewards + gamma * next_q_values.max(dim=1).values)")],
    "amax of detached values": [(TARGET, "    return rewards + gamma * (1 - terminated) * next_q_values.detach().amax(dim=1)")],
    # issue 41: a target computed under torch.no_grad() is a constant, as it should be, not "no gradient"
    "under torch.no_grad()": [(TARGET, "    with torch.no_grad():\n"
                                       "        return rewards + gamma * (1.0 - terminated) * next_q_values.max(dim=1).values")],
}

HUBER = "    return torch.where(error <= delta, 0.5 * error ** 2, delta * (error - 0.5 * delta)).mean()"
HUBER_WRONG = {
    "through .item(): the right value, no gradient": [
        (HUBER, "    return torch.tensor(torch.where(error <= delta, 0.5 * error ** 2, "
                "delta * (error - 0.5 * delta)).mean().item())")],
    "through numpy": [
        (HUBER, "    e = error.detach().numpy()\n"
                "    return torch.tensor(np.where(e <= delta, 0.5 * e ** 2, delta * (e - 0.5 * delta)).mean())")],
    "the squared error": [(HUBER, "    return (0.5 * error ** 2).mean()")],
    "no one half on the square": [(HUBER, "    return torch.where(error <= delta, error ** 2, delta * (error - 0.5 * delta)).mean()")],
    "the linear part without its offset": [(HUBER, "    return torch.where(error <= delta, 0.5 * error ** 2, delta * error).mean()")],
    "the sum, not the mean": [(".mean()", ".sum()")],
    "delta ignored": [(HUBER, "    return torch.where(error <= 1.0, 0.5 * error ** 2, error - 0.5).mean()")],
    "smooth L1 (the Huber loss divided by delta)": [
        (HUBER, "    return torch.nn.functional.smooth_l1_loss(q_values, targets, beta=delta)")],
    "Q detached instead of the targets": [("error = (q_values - targets).abs()", "error = (q_values.detach() - targets).abs()")],
}
HUBER_RIGHT = {
    "torch's huber_loss": [(HUBER, "    return torch.nn.functional.huber_loss(q_values, targets, delta=delta)")],
    "the clamped form": [(HUBER, "    quadratic = error.clamp(max=delta)\n"
                                 "    return (0.5 * quadratic ** 2 + delta * (error - quadratic)).mean()")],
    "targets detached": [("error = (q_values - targets).abs()", "error = (q_values - targets.detach()).abs()")],
}

PICKED = "    next_actions = greedy_actions(next_q_online)\n"
VALUED = "    next_values = next_q_target.gather(1, next_actions.unsqueeze(1)).squeeze(1)\n"
DOUBLE_RETURN = "    return rewards + gamma * (1.0 - terminated) * next_values"
DOUBLE_WRONG = {
    "plain DQN: the target network's max": [(VALUED, "    next_values = next_q_target.max(dim=1).values\n")],
    "the online network picks and values": [(VALUED, "    next_values = next_q_online.max(dim=1).values\n")],
    "the roles swapped": [(PICKED + VALUED, "    next_actions = greedy_actions(next_q_target)\n"
                                            "    next_values = next_q_online.gather(1, next_actions.unsqueeze(1)).squeeze(1)\n")],
    "no terminal mask": [(DOUBLE_RETURN, "    return rewards + gamma * next_values")],
    "the smaller of the two networks' values": [
        (VALUED, "    next_values = torch.min(next_q_target, next_q_online).gather(1, next_actions.unsqueeze(1)).squeeze(1)\n")],
    "(B, 1) values broadcast to (B, B)": [(".unsqueeze(1)).squeeze(1)", ".unsqueeze(1))")],
}
DOUBLE_RIGHT = {
    "indexing by rows": [(VALUED, "    next_values = next_q_target[torch.arange(len(rewards)), next_actions]\n")],
    "take_along_dim": [(PICKED + VALUED, "    picked = next_q_online.argmax(dim=1, keepdim=True)\n"
                                          "    next_values = torch.take_along_dim(next_q_target, picked, dim=1)[:, 0]\n")],
}

NO_GRAD = "    with torch.no_grad():  # the targets are constants of the regression\n"
ZERO_GRAD = "    optimizer.zero_grad()\n"
CLIP = "    torch.nn.utils.clip_grad_norm_(q_network.parameters(), config.max_grad_norm)\n"
STEP = "    optimizer.step()\n"
BACKWARD = "    loss.backward()\n"
Q_TAKEN = "    q_values = q_network(batch.observations).gather(1, batch.actions.unsqueeze(1)).squeeze(1)\n"
LOSS = "    loss = functions.huber_loss(q_values, targets, config.huber_delta)\n"
UPDATE_WRONG = {
    "no zero_grad: the gradients add up": [(ZERO_GRAD, "")],
    "no gradient clipping": [(CLIP, "")],
    "clipped after the step": [(CLIP + STEP, STEP + CLIP)],
    "the step before backward": [(BACKWARD + CLIP + STEP, STEP + BACKWARD + CLIP)],
    "always the double target": [("        if config.double_q:\n", "        if True:\n")],
    "Q of the greedy action, not of the action taken": [
        (Q_TAKEN, "    q_values = q_network(batch.observations).max(dim=1).values\n")],
    "the target network refreshed in the update": [
        ('    return {"loss"', '    target_network.load_state_dict(q_network.state_dict())\n    return {"loss"')],
    "delta left at its default": [(LOSS, "    loss = functions.huber_loss(q_values, targets)\n")],
    "gamma hard-coded to 0.99": [("config.gamma", "0.99")],
}
UPDATE_RIGHT = {
    # Harmless here: the online network only picks (argmax has no gradient) and the target network's weights
    # require none (dqn.train makes it so; the check's target network too).
    "no torch.no_grad around the targets": [(NO_GRAD, "    if True:  # (the no_grad forgotten)\n")],
    "the learner's own functions called directly": [
        ("functions.double_q_learning_target(", "double_q_learning_target("),
        ("functions.q_learning_target(", "q_learning_target("), ("functions.huber_loss(", "huber_loss(")],
    "targets detached instead of no_grad": [
        (NO_GRAD, "    if True:\n"), (LOSS, "    loss = functions.huber_loss(q_values, targets.detach(), config.huber_delta)\n")],
    "zero_grad(set_to_none=False)": [(ZERO_GRAD, "    optimizer.zero_grad(set_to_none=False)\n")],
}

ACT = "        epsilon = functions.epsilon_at(env_steps, config.epsilon_start, config.epsilon_end, config.epsilon_decay_steps)\n"
NEXT = "        next_pixels = games.encode()\n"
STEP = "        rewards, truncated, finished = games.step(actions)\n"
KEPT = "        kept = ~truncated\n"
ADVANCE = "        pixels = next_pixels\n"
COUNT = "        env_steps += config.num_envs\n"
LEARN_WHILE = ("        while env_steps >= config.learning_starts and \\\n"
               "                updates < (env_steps - config.learning_starts) // config.env_steps_per_update + 1:\n")
REFRESH_IF = "            if updates % config.target_update_every == 0:\n"
REFRESH = "                target_network.load_state_dict(q_network.state_dict())\n"
SAMPLE = "            batch = functions.sample(memory, config.batch_size, rng)\n"
RECORD = "        log.step(env_steps, epsilon, rewards, finished, updates)\n"
LOOP_WRONG = {
    "the target network refreshed every step": [(REFRESH_IF + REFRESH, ""),
                                                (RECORD, "        target_network.load_state_dict(q_network.state_dict())\n" + RECORD)],
    "the target network refreshed after every update": [(REFRESH_IF, "            if True:\n")],
    "the target network never refreshed": [(REFRESH_IF + REFRESH, "")],
    "the refresh counted in env steps, not updates": [(REFRESH_IF, "            if env_steps % config.target_update_every == 0:\n")],
    "updates from the first step (learning_starts ignored)": [
        (LEARN_WHILE, "        while updates < env_steps // config.env_steps_per_update:\n")],
    "warmed up once the memory holds a batch, not learning_starts": [
        (LEARN_WHILE, "        while len(memory) >= config.batch_size and updates < env_steps // config.env_steps_per_update:\n")],
    "at most one update a step (if, not while)": [(LEARN_WHILE, LEARN_WHILE.replace("while", "if", 1))],
    "an update whenever the env steps are a multiple of env_steps_per_update": [
        (LEARN_WHILE, "        if env_steps >= config.learning_starts and env_steps % config.env_steps_per_update == 0:\n")],
    "epsilon never decayed": [(ACT, "        epsilon = config.epsilon_start\n")],
    "epsilon from the updates, not the env steps": [(ACT, ACT.replace("epsilon_at(env_steps", "epsilon_at(updates"))],
    "the next observation from the reset (the first screens), not the step's": [
        ("    pixels = games.encode()\n", "    pixels = first_pixels = games.encode()\n"), (NEXT, "        next_pixels = first_pixels\n")],
    "the next observation read before the step (s' = s)": [(STEP + NEXT, NEXT + STEP)],
    "the observation never advanced": [(ADVANCE, "")],
    "a truncated game stored as terminal": [
        (KEPT, "        kept = np.ones(len(actions), bool)\n"), ("(rewards != 0)[kept]", "((rewards != 0) | truncated)[kept]")],
    "a truncated game stored, bootstrapping from the next game's start": [(KEPT, "        kept = np.ones(len(actions), bool)\n")],
    "terminated only where a point was won": [("(rewards != 0)[kept]", "(rewards > 0)[kept]")],
    "the budget counted in updates": [("    while not budget.exhausted(env_steps):\n", "    while not budget.exhausted(updates):\n")],
    "the budget counted in loop steps, one per step": [(COUNT, "        env_steps += 1\n")],
    "the history told before the step's updates": [(RECORD, ""), (COUNT, COUNT + RECORD)],
    "no history": [(RECORD, "")],
}
LOOP_RIGHT = {
    "memory.sample instead of functions.sample": [(SAMPLE, "            batch = memory.sample(config.batch_size, rng)\n")],
    "the updates due counted first": [
        (LEARN_WHILE, "        due = 0 if env_steps < config.learning_starts else \\\n"
                      "            (env_steps - config.learning_starts) // config.env_steps_per_update + 1\n"
                      "        for _ in range(due - updates):\n")],
    "the target network refreshed from a copy of the weights": [
        (REFRESH, "                target_network.load_state_dict({k: v.clone() for k, v in q_network.state_dict().items()})\n")],
    "the transitions selected with np.flatnonzero": [(KEPT, "        kept = np.flatnonzero(~truncated)\n")],
}

WRONG = {"epsilon": EPSILON_WRONG, "greedy": GREEDY_WRONG, "epsilon_greedy": EPSILON_GREEDY_WRONG, "target": TARGET_WRONG,
         "huber": HUBER_WRONG, "double_target": DOUBLE_WRONG, "update": UPDATE_WRONG, "loop": LOOP_WRONG}
RIGHT = {"epsilon": EPSILON_RIGHT, "greedy": GREEDY_RIGHT, "epsilon_greedy": EPSILON_GREEDY_RIGHT, "target": TARGET_RIGHT,
         "huber": HUBER_RIGHT, "double_target": DOUBLE_RIGHT, "update": UPDATE_RIGHT, "loop": LOOP_RIGHT}


@pytest.mark.parametrize("exercise, wrong", every(WRONG))
def test_each_check_fails_realistic_wrong_answers(lesson, exercise, wrong):
    assert not passes(lesson, exercise, WRONG[exercise][wrong])


@pytest.mark.parametrize("exercise, right", every(RIGHT))
def test_each_check_passes_correct_variants(lesson, exercise, right):
    assert passes(lesson, exercise, RIGHT[exercise][right])


def test_every_exercise_has_at_least_four_wrong_answers():
    assert set(WRONG) == set(RIGHT) == set(EXERCISES)
    assert all(len(answers) >= 4 for answers in WRONG.values())


def test_the_lessons_training_with_the_learners_loop_is_the_reference_training_bit_for_bit(lesson):
    """The solution's loop (Exercise 2.7) on the solution's pieces trains as dqn.train's own loop: same weights, same
    history (wall times aside), on the lesson's config with a shorter warm-up and more frequent target refreshes."""
    import dataclasses

    import numpy as np
    import torch

    from rlcourse.algos import dqn

    namespace = dict(lesson.namespace)
    for cell in ("lesson02-epsilon", "lesson02-greedy", "lesson02-target", "lesson02-huber", "lesson02-double",
                 "lesson02-update", "lesson02-loop"):
        lesson.run(cell, namespace)
    lesson_config = namespace["config"]
    config = dataclasses.replace(lesson_config, learning_starts=1_600, target_update_every=10)
    functions = dqn.DQNFunctions(**{name: namespace[name] for name in (
        "epsilon_at", "epsilon_greedy_actions", "q_learning_target", "double_q_learning_target", "huber_loss",
        "update", "training_loop")})
    learners, learners_history = dqn.train(config, seed=5, max_env_steps=3_200, progress=False, functions=functions)
    assert namespace["training_loop"].learner_calls == 1 and namespace["training_loop"].reference_calls == 0
    assert namespace["update"].learner_calls > 20  # the learner's update ran inside the learner's loop
    reference, reference_history = dqn.train(config, seed=5, max_env_steps=3_200, progress=False)
    assert reference_history.updates[-1] == (3_200 - 1_600) // config.env_steps_per_update + 1
    for name, value in reference.state_dict().items():
        assert torch.equal(value, learners.state_dict()[name]), name
    rows, learners_rows = reference_history.as_dict(), learners_history.as_dict()
    rows.pop("wall_time_s"), learners_rows.pop("wall_time_s")
    np.testing.assert_equal(learners_rows, rows)  # NaN where no game has finished yet, in both
