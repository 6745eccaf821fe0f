"""Research runs for lesson 05: PPO on the batched arm, then 1000 held-out targets.

    python scripts/train_reach.py NAME --task position --seconds 60 --envs 256 [--config JSON] [--seed 0]
    python scripts/train_reach.py NAME --env-steps 466944 ...   # an env-step budget instead of the wall time

Writes runs/reach_research/NAME.json (history, evaluation) and NAME.pt (the agent), each atomically. A NAME
that holds an earlier run's files is refused unless ``--overwrite`` says to replace them, and while a run
goes on it holds NAME.lock, so a second run of the same NAME at the same time refuses at once.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

import rlcourse
from rlcourse.algos import ppo
from rlcourse.checkpoints import OutputInUseError, atomic_write_bytes, refuse_earlier_run, run_lock
from rlcourse.envs.arm_reach import ArmReachVectorEnv, RewardWeights, evaluate_reach

FOLDER = "reach_research"
"""the runs folder the files go to: runs/reach_research/ (RLCOURSE_RUNS_DIR moves runs/)"""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name", help="the run's name: its files are runs/reach_research/NAME.json and NAME.pt")
    parser.add_argument("--task", default="position")
    parser.add_argument("--seconds", type=float, default=60)
    parser.add_argument("--env-steps", type=int, default=None,
                        help="train for this many env steps instead of --seconds (a budget that does not depend on "
                             "the machine's speed)")
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--nthread", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", default="{}")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--reward", default="{}", help="RewardWeights fields as JSON")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files of an earlier run of the same NAME (otherwise refused)")
    args = parser.parse_args(argv)

    out = rlcourse.runs_dir(FOLDER)
    try:  # held while it runs: a second run of the same NAME at the same time refuses at once
        with run_lock(out / f"{args.name}.lock", f"NAME {args.name}"):
            if not args.overwrite:
                refuse_earlier_run(f"NAME {args.name}", (out / f"{args.name}.pt", out / f"{args.name}.json"),
                                   instead="another NAME")
            train_and_evaluate(args, out)
    except OutputInUseError as error:
        parser.error(str(error))


def train_and_evaluate(args: argparse.Namespace, out: Path) -> None:
    """Train as the command line says, evaluate on 1000 held-out targets, write NAME.pt and NAME.json into ``out``."""
    torch.set_num_threads(args.torch_threads)
    defaults = dict(num_steps=32, update_epochs=5, num_minibatches=4, learning_rate=1e-3, hidden_sizes=(128, 128))
    config = ppo.PPOConfig(**{**defaults, **json.loads(args.config)})
    weights = RewardWeights(**json.loads(args.reward))
    envs = ArmReachVectorEnv(args.envs, nthread=args.nthread, task=args.task, reward_weights=weights)
    start = time.perf_counter()
    agent, history = ppo.train(envs, config, seed=args.seed, max_env_steps=args.env_steps,
                               max_seconds=None if args.env_steps else args.seconds, progress=False)
    train_s = time.perf_counter() - start
    ppo.save_agent(agent, out / f"{args.name}.pt")
    result = evaluate_reach(lambda o: agent.policy(o, deterministic=True), task=args.task, nthread=args.nthread)
    h = history.as_dict()
    summary = dict(reward=args.reward, name=args.name, task=args.task, seconds=train_s, env_steps=h["env_steps"][-1],
                   steps_per_s=h["env_steps"][-1] / train_s, success=result.success_rate,
                   median_mm=1000 * result.median_distance, mean_mm=1000 * result.mean_distance,
                   median_angle=result.median_angle, config=str(config), envs=args.envs, seed=args.seed,
                   curve=list(zip(h["wall_time_s"][::5], h["success_rate"][::5])))
    atomic_write_bytes(out / f"{args.name}.json", json.dumps(summary, indent=1, default=float).encode())
    print(json.dumps({k: v for k, v in summary.items() if k != "curve"}, default=float))
    print(result)


if __name__ == "__main__":
    main()
