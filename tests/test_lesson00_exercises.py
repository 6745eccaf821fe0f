"""Lesson 00's exercise checks against realistic wrong answers (each must fail) and correct variants (must pass).

Each wrong answer is the solution notebook's exercise cell with a line or a few changed; the check is the
notebook's own check cell (tests/lesson_checks.py runs both).
"""

import pytest
from lesson_checks import LessonCells, every  # tests/ is on the path under pytest

EXERCISES = {  # exercise cell: its check cell
    "discounted_return": ("cell-09", "cell-11"),
    "policy_evaluation": ("lesson00-evaluation", "lesson00-evaluation-check"),
    "value_iteration": ("lesson00-value-iteration", "lesson00-value-iteration-check"),
    "epsilon_greedy": ("lesson00-epsilon-greedy", "lesson00-epsilon-greedy-check"),
    "q_learning_update": ("lesson00-update", "lesson00-update-check"),
}


@pytest.fixture(scope="module")
def lesson():
    # the set-up, the parameters, and FrozenLake's model (the checks of 0.2 and 0.3 use it)
    return LessonCells("00_tour", setup=("cell-01", "cell-03", "lesson00-lake", "lesson00-model"))


def passes(lesson, exercise: str, replacements) -> bool:
    return lesson.check_passes(*EXERCISES[exercise], tuple(replacements))


@pytest.mark.parametrize("exercise", EXERCISES)
def test_the_solution_passes_its_check(lesson, exercise):
    assert passes(lesson, exercise, ())


# ---- 0.1 the discounted return ----------------------------------------------------------------
SOLVED = ("    rewards = np.asarray(rewards, dtype=np.float64)\n"
          "    return float(np.sum(rewards * gamma ** np.arange(len(rewards))))\n")
RETURN_WRONG = {
    "undiscounted": "    return float(np.sum(rewards))\n",
    "discounted from gamma^1": "    return float(np.sum(rewards * gamma ** np.arange(1, len(rewards) + 1)))\n",
    "rewards in reverse order": "    return float(np.sum(rewards[::-1] * gamma ** np.arange(len(rewards))))\n",
    "gamma times t, not to the power t": "    return float(np.sum(rewards * gamma * np.arange(len(rewards))))\n",
    "the last reward left out": "    return float(np.sum(rewards[:-1] * gamma ** np.arange(len(rewards) - 1)))\n",
    "the returns to go, not the return": ("    g, out = 0.0, []\n    for r in rewards[::-1]:\n        g = r + gamma * g\n"
                                          "        out.append(g)\n    return np.array(out[::-1])\n"),
    "an int cast": "    return int(np.sum(np.asarray(rewards) * gamma ** np.arange(len(rewards))))\n",
}
RETURN_RIGHT = {
    "a loop from the end": "    g = 0.0\n    for r in reversed(list(rewards)):\n        g = r + gamma * g\n    return float(g)\n",
    "a loop from the start": ("    total = 0.0\n    for t, r in enumerate(rewards):\n        total += gamma**t * r\n"
                              "    return total\n"),
}

# ---- 0.2 policy evaluation --------------------------------------------------------------------
SWEEP = "        new_values = (policy * (rewards + gamma * transitions @ values)).sum(axis=1)\n"
EVALUATION_LOOP = ("    for _ in range(max_sweeps):\n" + SWEEP +
                   "        change = np.max(np.abs(new_values - values))\n        values = new_values\n"
                   "        if change < tolerance:\n            break\n")
EVALUATION_WRONG = {
    "the max over actions, not the policy's expectation": [
        (SWEEP, "        new_values = (rewards + gamma * transitions @ values).max(axis=1)\n")],
    "the policy ignored: a plain mean over actions": [
        (SWEEP, "        new_values = (rewards + gamma * transitions @ values).mean(axis=1)\n")],
    "the discount forgotten": [(SWEEP, "        new_values = (policy * (rewards + transitions @ values)).sum(axis=1)\n")],
    "the transition probabilities forgotten: the agent stays where it is": [
        (SWEEP, "        new_values = (policy * (rewards + gamma * values[:, None])).sum(axis=1)\n")],
    "the most likely next state only": [
        (SWEEP, "        new_values = (policy * (rewards + gamma * values[transitions.argmax(axis=2)])).sum(axis=1)\n")],
    "one sweep, no loop": [(EVALUATION_LOOP, SWEEP.replace("        ", "    ", 1) + "    values = new_values\n")],
    "the discount applied to the reward too": [
        (SWEEP, "        new_values = (policy * gamma * (rewards + transitions @ values)).sum(axis=1)\n")],
    "the sum over states, not actions": [
        (SWEEP, "        new_values = (policy * (rewards + gamma * transitions @ values)).sum(axis=0)\n")],
    "stops after the first sweep": [("        if change < tolerance:\n            break\n", "        break\n")],
}
EVALUATION_RIGHT = {
    "in place, state by state (Gauss-Seidel)": [(EVALUATION_LOOP,
        "    for _ in range(max_sweeps):\n        change = 0.0\n        for s in range(len(values)):\n"
        "            new = policy[s] @ (rewards[s] + gamma * transitions[s] @ values)\n"
        "            change = max(change, abs(new - values[s]))\n            values[s] = new\n"
        "        if change < tolerance:\n            break\n")],
    "einsum": [(SWEEP, "        new_values = np.einsum('sa,sa->s', policy, rewards + gamma * np.einsum('sat,t->sa', "
                       "transitions, values))\n")],
}

# ---- 0.3 value iteration ----------------------------------------------------------------------
BACKUP = "        new_q_values = rewards + gamma * transitions @ q_values.max(axis=1)\n"
ITERATION_LOOP = ("    for _ in range(max_sweeps):\n" + BACKUP +
                  "        change = np.max(np.abs(new_q_values - q_values))\n        q_values = new_q_values\n"
                  "        if change < tolerance:\n            break\n")
ITERATION_WRONG = {
    "the discount forgotten": [(BACKUP, "        new_q_values = rewards + transitions @ q_values.max(axis=1)\n")],
    "the transition probabilities forgotten: the sum over reachable states": [
        (BACKUP, "        new_q_values = rewards + gamma * (transitions > 0) @ q_values.max(axis=1)\n")],
    "the most likely next state only": [
        (BACKUP, "        new_q_values = rewards + gamma * q_values.max(axis=1)[transitions.argmax(axis=2)]\n")],
    "the mean over next actions (the uniform policy's value)": [
        (BACKUP, "        new_q_values = rewards + gamma * transitions @ q_values.mean(axis=1)\n")],
    "returns V*, not Q*": [("    return q_values\n", "    return q_values.max(axis=1)\n")],
    "one sweep, no loop": [(ITERATION_LOOP, BACKUP.replace("        ", "    ", 1) + "    q_values = new_q_values\n")],
    "the max over states, not over next actions": [("q_values.max(axis=1)\n", "q_values.max(axis=0)\n")],
}
ITERATION_RIGHT = {
    "V iterated, Q read off at the end": [(ITERATION_LOOP,
        "    values = np.zeros(transitions.shape[0])\n    for _ in range(max_sweeps):\n"
        "        new_values = (rewards + gamma * transitions @ values).max(axis=1)\n"
        "        change = np.max(np.abs(new_values - values))\n        values = new_values\n"
        "        if change < tolerance:\n            break\n"
        "    q_values = rewards + gamma * transitions @ values\n")],
    "in place, state by state": [(ITERATION_LOOP,
        "    for _ in range(max_sweeps):\n        change = 0.0\n        for s in range(rewards.shape[0]):\n"
        "            new = rewards[s] + gamma * transitions[s] @ q_values.max(axis=1)\n"
        "            change = max(change, np.max(np.abs(new - q_values[s])))\n            q_values[s] = new\n"
        "        if change < tolerance:\n            break\n")],
}

# ---- 0.4 epsilon-greedy -----------------------------------------------------------------------
EXPLORE = "    if rng.random() < epsilon:\n        return int(rng.integers(len(q_values)))\n"
GREEDY = "    best = np.flatnonzero(q_values == np.max(q_values))\n    return int(rng.choice(best))\n"
EPSILON_WRONG = {
    "the random action never the greedy one": [
        (EXPLORE, "    if rng.random() < epsilon:\n"
                  "        others = np.flatnonzero(q_values != np.max(q_values))\n"
                  "        return int(rng.choice(others)) if len(others) else int(np.argmax(q_values))\n")],
    "ties always to the first action": [(GREEDY, "    return int(np.argmax(q_values))\n")],
    "ties always to the last action": [(GREEDY, "    return int(len(q_values) - 1 - np.argmax(q_values[::-1]))\n")],
    "explores with probability 1 - epsilon": [("if rng.random() < epsilon:", "if rng.random() > epsilon:")],
    "the generator ignored: NumPy's global one": [
        (EXPLORE + GREEDY, "    if np.random.random() < epsilon:\n        return int(np.random.randint(len(q_values)))\n"
                           "    best = np.flatnonzero(q_values == np.max(q_values))\n    return int(np.random.choice(best))\n")],
    "a generator of its own, unseeded": [(EXPLORE, "    rng = np.random.default_rng()\n" + EXPLORE)],
    "a generator of its own, always seeded 0": [(EXPLORE, "    rng = np.random.default_rng(0)\n" + EXPLORE)],
    "the worst action, not the best": [("q_values == np.max(q_values)", "q_values == np.min(q_values)")],
    "one fewer action to explore": [("rng.integers(len(q_values))", "rng.integers(len(q_values) - 1)")],
}
EPSILON_RIGHT = {
    "the random action from rng.choice": [("int(rng.integers(len(q_values)))", "int(rng.choice(len(q_values)))")],
    "the greedy pick by an index": [(GREEDY, "    best = np.flatnonzero(q_values == q_values.max())\n"
                                             "    return int(best[rng.integers(len(best))])\n")],
    "the coin drawn whatever epsilon, the random action drawn first": [
        (EXPLORE, "    explore, random_action = rng.random() < epsilon, int(rng.integers(len(q_values)))\n"
                  "    if explore:\n        return random_action\n")],
}

# ---- 0.5 the Q-learning update ----------------------------------------------------------------
TARGET = "    target = reward if terminated else reward + gamma * np.max(q_table[next_state])\n"
UPDATE_WRONG = {
    "a terminal state bootstrapped": [(TARGET, "    target = reward + gamma * np.max(q_table[next_state])\n")],
    "a truncated episode treated as terminated": [
        (TARGET, "    target = reward if terminated or truncated else reward + gamma * np.max(q_table[next_state])\n")],
    "the mean of the next values, not the max": [("np.max(q_table[next_state])", "np.mean(q_table[next_state])")],
    "the same action's next value (SARSA without the next action)": [
        ("np.max(q_table[next_state])", "q_table[next_state, action]")],
    "the max of the current state": [("np.max(q_table[next_state])", "np.max(q_table[state])")],
    "the old value forgotten": [("    q_table[state, action] += learning_rate * error\n",
                                 "    q_table[state, action] = learning_rate * target\n")],
    "the whole step, no learning rate": [("    q_table[state, action] += learning_rate * error\n",
                                          "    q_table[state, action] = target\n")],
    "a copy updated, the table left as it was": [(TARGET, "    q_table = q_table.copy()\n" + TARGET)],
    "the discount on the reward too": [(TARGET, "    target = gamma * reward if terminated else gamma * (reward + np.max(q_table[next_state]))\n")],
    "the TD error after the update": [("    return float(error)\n", "    return float(target - q_table[state, action])\n")],
    "the whole row updated": [("    error = target - q_table[state, action]\n    q_table[state, action] += learning_rate * error\n",
                               "    error = target - q_table[state, action]\n    q_table[state] += learning_rate * error\n")],
}
UPDATE_RIGHT = {
    "the mask as a factor": [(TARGET, "    target = reward + gamma * (1.0 - terminated) * q_table[next_state].max()\n")],
    "the weighted average form": [
        ("    q_table[state, action] += learning_rate * error\n",
         "    q_table[state, action] = (1 - learning_rate) * q_table[state, action] + learning_rate * target\n")],
}

WRONG = {
    "discounted_return": {name: [(SOLVED, body)] for name, body in RETURN_WRONG.items()},
    "policy_evaluation": EVALUATION_WRONG,
    "value_iteration": ITERATION_WRONG,
    "epsilon_greedy": EPSILON_WRONG,
    "q_learning_update": UPDATE_WRONG,
}
RIGHT = {
    "discounted_return": {name: [(SOLVED, body)] for name, body in RETURN_RIGHT.items()},
    "policy_evaluation": EVALUATION_RIGHT,
    "value_iteration": ITERATION_RIGHT,
    "epsilon_greedy": EPSILON_RIGHT,
    "q_learning_update": UPDATE_RIGHT,
}


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # a wrong sweep may overflow on its way to the guard
@pytest.mark.parametrize("exercise, wrong", every(WRONG))
def test_a_wrong_answer_fails_its_check(lesson, exercise, wrong):
    assert not passes(lesson, exercise, WRONG[exercise][wrong])


@pytest.mark.parametrize("exercise, right", every(RIGHT))
def test_a_correct_variant_passes_its_check(lesson, exercise, right):
    assert passes(lesson, exercise, RIGHT[exercise][right])
