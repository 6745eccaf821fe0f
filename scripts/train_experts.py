"""Train lesson 05's MuJoCo locomotion experts with the course's PPO and keep the best of each.

    python scripts/train_experts.py Hopper-v5 --minutes 15 --seed 0
    python scripts/train_experts.py Ant-v5 --minutes 40 --seed 0 --output runs/experts

Every ``--eval-every`` seconds of training the deterministic policy flies ``--eval-episodes``
episodes (always the same seeds, never used in training); the best so far is written to
``<output>/<env id>.pt`` (weights and observation statistics, atomically, no pickle) and its
evaluation to ``<output>/experts.json``. Returns swing between evaluations: keeping the best
is part of the recipe. The default output is rlcourse/experts/, the files lesson 05 loads.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import rlcourse
from rlcourse.algos import ppo
from rlcourse.paths import REPO_ROOT

# Ant's 105-value observation includes 78 contact forces that are almost always 0; without
# them it has 27 values and trains faster (the prototype: about 870 after 1.2M steps).
ENV_KWARGS = {"Ant-v5": {"include_cfrc_ext_in_observation": False}}
CONFIG = ppo.PPOConfig(num_envs=8, num_steps=256, learning_rate=3e-4, update_epochs=10, num_minibatches=32,
                       hidden_sizes=(64, 64))
EVAL_SEED = 10_000


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("env_id", help="a Gymnasium MuJoCo env id, e.g. Hopper-v5")
    parser.add_argument("--minutes", type=float, default=15.0, help="wall time of training")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-every", type=float, default=60.0, help="seconds of training between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--output", type=Path, default=REPO_ROOT / "rlcourse" / "experts")
    parser.add_argument("--torch-threads", type=int, default=1)
    args = parser.parse_args(argv)

    torch.set_num_threads(args.torch_threads)
    rlcourse.seed_everything(args.seed)
    env_kwargs = ENV_KWARGS.get(args.env_id, {})
    try:
        eval_env = gym.make(args.env_id, **env_kwargs)
    except gym.error.Error as error:
        raise SystemExit(f"cannot make {args.env_id!r}: {error}") from error
    args.output.mkdir(parents=True, exist_ok=True)
    expert_path = args.output / f"{args.env_id}.pt"
    best = {"mean_return": -np.inf}
    last_eval = [0.0]
    start = time.perf_counter()

    def evaluate_and_keep_best(history: ppo.History, agent: ppo.Agent) -> None:
        elapsed = time.perf_counter() - start
        if elapsed - last_eval[0] < args.eval_every and elapsed < args.minutes * 60:
            return
        last_eval[0] = elapsed
        result = rlcourse.evaluate(eval_env, agent.policy, episodes=args.eval_episodes, seed=EVAL_SEED)
        print(f"{elapsed / 60:5.1f} min, {history.env_steps[-1]:>9,} steps: return {result.mean_return:8.1f} "
              f"+- {result.std_return:6.1f} (training {history.mean_return[-1]:8.1f})", flush=True)
        if result.mean_return > best["mean_return"]:
            ppo.save_agent(agent, expert_path)
            best.update(mean_return=result.mean_return, std_return=result.std_return,
                        episodes=args.eval_episodes, eval_seed=EVAL_SEED, env_steps=history.env_steps[-1],
                        minutes=round(elapsed / 60, 2))

    ppo.train(lambda: gym.make(args.env_id, **env_kwargs), CONFIG, seed=args.seed, total_steps=10**10,
              max_seconds=args.minutes * 60, callback=evaluate_and_keep_best, description=args.env_id)
    summary_path = args.output / "experts.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    summary[args.env_id] = dict(best, env_kwargs=env_kwargs, seed=args.seed, train_minutes=args.minutes,
                                config=str(CONFIG),
                                command=f"python scripts/train_experts.py {args.env_id} --minutes {args.minutes} "
                                        f"--seed {args.seed}")
    summary_path.write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(f"best: {best['mean_return']:.1f} -> {expert_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
