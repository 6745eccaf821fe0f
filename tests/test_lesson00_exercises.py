"""Lesson 00's exercise check (0.1, the discounted return) against realistic wrong answers, and correct variants.

Each wrong answer is the solution cell with its body replaced; the check cell is the notebook's own.
"""

import pytest

from tests.lesson_checks import LessonCells

SOLVED = ("    rewards = np.asarray(rewards, dtype=np.float64)\n"
          "    return float(np.sum(rewards * gamma ** np.arange(len(rewards))))\n")

WRONG = {
    "undiscounted": "    return float(np.sum(rewards))\n",
    "discounted from gamma^1": "    return float(np.sum(rewards * gamma ** np.arange(1, len(rewards) + 1)))\n",
    "rewards in reverse order": "    return float(np.sum(rewards[::-1] * gamma ** np.arange(len(rewards))))\n",
    "gamma times t, not to the power t": "    return float(np.sum(rewards * gamma * np.arange(len(rewards))))\n",
    "the last reward left out": "    return float(np.sum(rewards[:-1] * gamma ** np.arange(len(rewards) - 1)))\n",
    "the returns to go, not the return": ("    g, out = 0.0, []\n    for r in rewards[::-1]:\n        g = r + gamma * g\n"
                                          "        out.append(g)\n    return np.array(out[::-1])\n"),
    "an int cast": "    return int(np.sum(np.asarray(rewards) * gamma ** np.arange(len(rewards))))\n",
}
CORRECT = {
    "a loop from the end": "    g = 0.0\n    for r in reversed(list(rewards)):\n        g = r + gamma * g\n    return float(g)\n",
    "a loop from the start": ("    total = 0.0\n    for t, r in enumerate(rewards):\n        total += gamma**t * r\n"
                              "    return total\n"),
}


@pytest.fixture(scope="module")
def lesson():
    return LessonCells("00_tour", setup=("cell-01",))


@pytest.mark.parametrize("body", list(WRONG.values()), ids=list(WRONG))
def test_a_wrong_discounted_return_fails_the_check(lesson, body):
    assert not lesson.check_passes("cell-09", "cell-11", ((SOLVED, body),))


@pytest.mark.parametrize("body", [SOLVED, *CORRECT.values()], ids=["the solution", *CORRECT])
def test_the_solution_and_correct_variants_pass(lesson, body):
    assert lesson.check_passes("cell-09", "cell-11", ((SOLVED, body),))
