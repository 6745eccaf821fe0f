"""Train PPO on DiffDriveNav-v0 from the command line and evaluate it on held-out layouts.

    python scripts/train_nav.py --level default --seconds 600 --seed 0 --out runs/nav/d0

Writes the agent (``agent.pt``), the training history (``history.json``) and the evaluation
(``result.json``) under ``--out``, each atomically. An ``--out`` that holds an earlier run's files is
refused unless ``--overwrite`` says to replace them (to continue a run, train into a new folder with
``--init-from OLD/agent.pt``), and while a run goes on it holds ``--out``/run.lock, so a second run
given the same ``--out`` at the same time refuses at once. The lesson notebook does the same with a
smaller budget; this script is for the research behind it (results/04_research.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import torch

import rlcourse  # noqa: F401  (MUJOCO_GL first)
from rlcourse.algos import ppo
from rlcourse.checkpoints import OutputInUseError, atomic_write_bytes, refuse_earlier_run, run_lock
from rlcourse.envs.diff_drive_nav import DiffDriveNavVectorEnv
from rlcourse.evaluation import evaluate_vector_env

OUTPUT_FILES = ("agent.pt", "history.json", "result.json")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level", default="default")
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--steps", type=int, default=None, help="env steps (default: no limit; --seconds binds)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2, help="physics threads")
    parser.add_argument("--torch-threads", type=int, default=1,
                        help="torch threads (1: torch's spinning threads would steal the physics' cores)")
    parser.add_argument("--eval-episodes", type=int, default=500)
    parser.add_argument("--init-from", help="an agent.pt to continue training (curriculum)")
    parser.add_argument("--env", default="{}", help="JSON of DiffDriveNavEnv keyword arguments")
    parser.add_argument("--config", default='{"num_envs": 64, "num_steps": 64, "num_minibatches": 8}',
                        help="JSON of PPOConfig fields (default: the lesson's; the rest are PPOConfig's defaults)")
    parser.add_argument("--out", required=True, help="the folder agent.pt, history.json and result.json go to")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files of an earlier run in --out (otherwise refused)")
    args = parser.parse_args(argv)

    torch.set_num_threads(args.torch_threads)
    env_kwargs = dict(level=args.level, **json.loads(args.env))
    overrides = json.loads(args.config)
    if "hidden_sizes" in overrides:
        overrides["hidden_sizes"] = tuple(overrides["hidden_sizes"])
    config = dataclasses.replace(ppo.PPOConfig(), **overrides)
    out = Path(args.out)
    try:  # held while it runs: a second run given the same --out at the same time refuses at once
        with run_lock(out / "run.lock", f"--out {args.out}"):
            if not args.overwrite:
                refuse_earlier_run(f"--out {args.out}", [out / name for name in OUTPUT_FILES], instead="another --out",
                                   resume=f"--init-from {out / 'agent.pt'} --out NEW_FOLDER")
            train_and_evaluate(args, config, env_kwargs, out)
    except OutputInUseError as error:
        parser.error(str(error))


def train_and_evaluate(args: argparse.Namespace, config: ppo.PPOConfig, env_kwargs: dict, out: Path) -> None:
    """Train as the command line says, evaluate on held-out layouts, and write OUTPUT_FILES into ``out``."""
    envs = DiffDriveNavVectorEnv(config.num_envs, nthread=args.threads, **env_kwargs)
    agent = ppo.load_agent(args.init_from) if args.init_from else None
    start = time.perf_counter()
    agent, history = ppo.train(envs, config, seed=args.seed, max_env_steps=args.steps, max_seconds=args.seconds,
                               agent=agent)
    train_seconds = time.perf_counter() - start
    ppo.save_agent(agent, out / "agent.pt")

    eval_envs = DiffDriveNavVectorEnv(50, nthread=args.threads, **env_kwargs)
    result = evaluate_vector_env(eval_envs, agent.policy, episodes=args.eval_episodes, seed=100_000)
    summary = dict(level=args.level, seed=args.seed, env_kwargs=env_kwargs, config=dataclasses.asdict(config),
                   train_seconds=train_seconds, env_steps=history.env_steps[-1],
                   steps_per_second=history.env_steps[-1] / train_seconds,
                   eval_success_rate=result.success_rate, eval_collision_rate=result.collision_rate,
                   eval_mean_return=result.mean_return, eval_mean_length=result.mean_length,
                   train_success_last5=sum(history.success_rate[-5:]) / 5)
    atomic_write_bytes(out / "history.json", json.dumps(history.as_dict()).encode())
    atomic_write_bytes(out / "result.json", json.dumps(summary, indent=1).encode())
    print(json.dumps({k: v for k, v in summary.items() if k != "config"}, indent=1))


if __name__ == "__main__":
    main()
