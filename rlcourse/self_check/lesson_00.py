"""Lesson 00's self-check: terminated against truncated (and what each means for a target), the discounted return,
the Bellman expectation equation, MuJoCo's model and data."""

from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Self-check: lesson 00", (
    Question(
        "An episode of `FrozenLake-v1` reaches its time limit on a frozen tile. What does the last `step` return, "
        "and what is Q-learning's target for that last transition?",
        choices={
            "a": "`terminated=True`, `truncated=False`; the target is $r$",
            "b": "`terminated=False`, `truncated=True`; the target is $r + \\gamma \\max_{a'} Q(s', a')$",
            "c": "`terminated=False`, `truncated=True`; the target is $r$, since the episode is over",
            "d": "`terminated=True`, `truncated=True`; the target is $r$",
        },
        answer="b",
        explanation="The task did not end (no hole, no goal); the clock stopped it. *Truncated* says the episode "
                    "could have gone on, so the target still counts what the tile is worth, "
                    "$\\max_{a'} Q(s', a')$. Only a terminal state (a hole or the goal) has no future. PPO's "
                    "advantages in lessons 04 and 05, and the critic of lesson 03, bootstrap past a time limit the "
                    "same way.",
        hint="Reread section 1 (which flag means the task itself ended?) and the first point of section 6.",
    ),
    Question(
        "The rewards of an episode are $r = (1, 1, 1, 1)$ and $\\gamma = 0.5$. What is the discounted return $G$?",
        answer=1.875, tolerance=1e-3,
        explanation="$G = 1 + 0.5 + 0.25 + 0.125 = 1.875$: each step later is worth half as much. With "
                    "$\\gamma = 1$ it would be 4, the episode's length.",
        hint="Write out $\\sum_t \\gamma^t r_t$ term by term, starting from $t = 0$.",
    ),
    Question(
        "In a state $s$ a policy takes action $a$ or action $b$, with probability 1/2 each. Action $a$ gives a "
        "reward of 1 and ends the episode; action $b$ gives a reward of 0 and always leads to a state $s'$ with "
        "$V^\\pi(s') = 2$. With $\\gamma = 0.9$, what is $V^\\pi(s)$?",
        answer=1.4, tolerance=1e-3,
        explanation="The Bellman expectation equation: $V^\\pi(s) = \\tfrac12 (1 + 0.9 \\cdot 0) + "
                    "\\tfrac12 (0 + 0.9 \\cdot 2) = 0.5 + 0.9 = 1.4$. After $a$ the episode has ended, and a "
                    "terminal state is worth 0. The optimal value would take the better action instead of the "
                    "average: $\\max(1, 1.8) = 1.8$, the Bellman optimality equation.",
        hint="Reread section 4: average over the actions the bracket $r(s, a) + \\gamma \\sum_{s'} p(s' \\mid s, a) "
             "V^\\pi(s')$.",
    ),
    Question(
        "In MuJoCo, where is the pendulum's angle kept while you step it?",
        choices={
            "a": "in `MjModel`, which holds the geometry and the time step",
            "b": "in `MjData.qpos`, the state `mj_step` advances",
            "c": "in the MJCF text, which `mj_step` rewrites",
        },
        answer="b",
        explanation="`MjModel` is what does not change (geometry, masses, the time step); `MjData` is the state "
                    "(`qpos`, `qvel`, `time`) and everything computed from it. Two `MjData` of one model are two "
                    "simulations of the same robot, which is how the course runs many environments at once.",
        hint="Reread section 8: which of the two objects holds what changes?",
    ),
))
