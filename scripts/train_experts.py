"""Train lesson 06's MuJoCo locomotion experts with the course's PPO or TD3 and keep the best of each.

    python scripts/train_experts.py Hopper-v5 --minutes 15 --seed 0                         # into runs/experts/
    python scripts/train_experts.py HalfCheetah-v5 --algo td3 --minutes 35 --seed 0
    python scripts/train_experts.py Ant-v5 --algo td3 --minutes 80 --seed 0 --output rlcourse/experts  # to ship it

PPO (lesson 04's, 8 envs) is quick per step and enough for Hopper and Walker2d; TD3 (lesson
02's, one env, one update per step) is slow per step but learns HalfCheetah and Ant from far
fewer steps, where PPO stalls (HalfCheetah 1935 after 24 minutes of PPO).

Every ``--eval-every`` seconds of training the deterministic policy flies ``--eval-episodes``
episodes (always the same seeds, never used in training); the best so far is written to
``<output>/<env id>.pt`` (weights and observation statistics, atomically, no pickle) and its
evaluation to ``<output>/experts.json``. Returns swing between evaluations: keeping the best
is part of the recipe.

The default output is runs/experts/, beside the shipped experts in rlcourse/experts/ (the files
lesson 06 loads), which change only when ``--output rlcourse/experts`` asks for it. An expert already
in the output folder is the one to beat: the run writes its own only when an evaluation returns more
than that expert's (as its experts.json records it), unless ``--replace`` says to replace it anyway.
Everything the run needs (the env, the output folder, its experts.json) is read before training, and
while a run goes on it holds ``<output>/<env id>.lock``, so a second run of the same env into the same
folder refuses at once.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import rlcourse
from rlcourse.algos import ddpg, ppo
from rlcourse.checkpoints import OutputInUseError, atomic_write_bytes, run_lock
from rlcourse.paths import REPO_ROOT

# Ant's 105-value observation includes 78 contact forces that are almost always 0; without
# them it has 27 values and trains faster (the prototype: about 870 after 1.2M steps).
ENV_KWARGS = {"Ant-v5": {"include_cfrc_ext_in_observation": False}}
PPO_CONFIG = ppo.PPOConfig(num_envs=8, num_steps=256, learning_rate=3e-4, update_epochs=10, num_minibatches=32,
                       hidden_sizes=(64, 64))
TD3_CONFIG = ddpg.DDPGConfig(hidden_sizes=(128, 128), learning_starts=10_000, eval_every_steps=10_000,
                             eval_episodes=10)
EVAL_SEED = 10_000


def make_parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/train_experts.py``."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("env_id", help="a Gymnasium MuJoCo env id, e.g. Hopper-v5")
    parser.add_argument("--algo", choices=("ppo", "td3"), default="ppo")
    parser.add_argument("--minutes", type=float, default=15.0, help="wall time of training")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-every", type=float, default=60.0,
                        help="PPO: seconds of training between evaluations (TD3 evaluates every 10k env steps)")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--output", type=Path, default=REPO_ROOT / "runs" / "experts",
                        help="the folder <env id>.pt and experts.json go to (default: runs/experts; the shipped "
                             "experts are in rlcourse/experts)")
    parser.add_argument("--replace", action="store_true",
                        help="write this run's best even where the output folder's expert did better")
    parser.add_argument("--torch-threads", type=int, default=1)
    return parser


def read_experts(summary_path: Path) -> dict:
    """The output folder's experts.json (``{}`` where there is none): env id -> that expert's evaluation.

    Raises:
        ValueError: it is not a JSON object of objects, with what to do.
    """
    if not summary_path.exists():
        return {}
    fix = f"fix it, or move it away to start a new one (git checkout {summary_path} restores a shipped one)"
    try:
        summary = json.loads(summary_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{summary_path} is not readable ({type(error).__name__}: {error}): {fix}.") from None
    if not isinstance(summary, dict) or not all(isinstance(entry, dict) for entry in summary.values()):
        raise ValueError(f"{summary_path} is not a JSON object of env id -> evaluation: {fix}.")
    return summary


def return_to_beat(env_id: str, expert_path: Path, summary: dict, replace: bool) -> float:
    """The return this run must beat to write its expert: the output folder's expert's, or -inf.

    Raises:
        ValueError: an expert whose return is not recorded (which cannot be compared), unless ``replace``.
    """
    if replace or not expert_path.exists():
        return -np.inf
    recorded = summary.get(env_id, {}).get("mean_return")
    if isinstance(recorded, bool) or not isinstance(recorded, (int, float)) or not np.isfinite(recorded):
        raise ValueError(f"{expert_path} has no evaluation in {expert_path.parent / 'experts.json'}, so whether this "
                         "run does better cannot be told: choose another --output, or add --replace to replace it.")
    return float(recorded)


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    env_kwargs = ENV_KWARGS.get(args.env_id, {})
    try:
        eval_env = gym.make(args.env_id, **env_kwargs)
    except gym.error.Error as error:
        raise SystemExit(f"cannot make {args.env_id!r}: {error}") from error
    if args.output.exists() and not args.output.is_dir():
        parser.error(f"--output {args.output} is a file, not a folder: name a folder (it is made if missing).")
    args.output.mkdir(parents=True, exist_ok=True)
    expert_path = args.output / f"{args.env_id}.pt"
    try:  # held while it runs: a second run of this env into this folder at the same time refuses at once
        with run_lock(args.output / f"{args.env_id}.lock", f"--output {args.output}, {args.env_id}"):
            try:  # everything the run needs, read before training
                summary = read_experts(args.output / "experts.json")
                to_beat = return_to_beat(args.env_id, expert_path, summary, args.replace)
            except ValueError as error:
                parser.error(f"{error} Nothing was trained.")
            return train_and_keep_best(args, env_kwargs, eval_env, expert_path, to_beat)
    except OutputInUseError as error:
        parser.error(str(error))


def train_and_keep_best(args: argparse.Namespace, env_kwargs: dict, eval_env: gym.Env, expert_path: Path,
                        to_beat: float) -> int:
    """Train, write each evaluation that beats ``to_beat`` (and the run's best before it) to ``expert_path``, then
    record the best in experts.json; returns the exit status."""
    torch.set_num_threads(args.torch_threads)
    rlcourse.seed_everything(args.seed)
    best = {"mean_return": to_beat}  # what is in expert_path: the earlier expert's return until this run beats it
    run_best = [-np.inf]
    last_eval = [0.0]
    start = time.perf_counter()

    def evaluate_and_keep_best(history: ppo.History, agent: ppo.Agent) -> None:
        elapsed = time.perf_counter() - start
        if elapsed - last_eval[0] < args.eval_every and elapsed < args.minutes * 60:
            return
        last_eval[0] = elapsed
        result = rlcourse.evaluate(eval_env, agent.policy, episodes=args.eval_episodes, seed=EVAL_SEED)
        keep_if_best(result.mean_return, result.std_return, history.env_steps[-1],
                     lambda: ppo.save_agent(agent, expert_path))

    def keep_if_best(mean_return: float, std_return: float, env_steps: int, save) -> None:
        elapsed = time.perf_counter() - start
        print(f"{elapsed / 60:5.1f} min, {env_steps:>9,} steps: return {mean_return:8.1f} +- {std_return:6.1f}",
              flush=True)
        run_best[0] = max(run_best[0], mean_return)
        if mean_return > best["mean_return"]:
            save()
            best.update(mean_return=mean_return, std_return=std_return, episodes=args.eval_episodes,
                        eval_seed=EVAL_SEED, env_steps=env_steps, minutes=round(elapsed / 60, 2))

    make_env = lambda: gym.make(args.env_id, **env_kwargs)  # noqa: E731
    if args.algo == "ppo":
        config = PPO_CONFIG
        ppo.train(make_env, config, seed=args.seed, max_seconds=args.minutes * 60,
                  callback=evaluate_and_keep_best, description=args.env_id)
    else:
        config = dataclasses.replace(TD3_CONFIG, eval_episodes=args.eval_episodes, eval_seed=EVAL_SEED)

        def on_evaluation(history: ddpg.History, agent: ddpg.Agent) -> None:
            result = history.evaluations[-1]
            checkpoint = history.checkpoints[-1]
            keep_if_best(result.mean_return, result.std_return, history.env_steps[-1],
                         lambda: atomic_write_bytes(expert_path, Path(checkpoint).read_bytes()))

        ddpg.train(make_env, config, seed=args.seed, max_seconds=args.minutes * 60, callback=on_evaluation,
                   checkpoint_dir=REPO_ROOT / "runs" / "experts_td3" / f"{args.env_id}_seed{args.seed}",
                   description=args.env_id)
    if run_best[0] == -np.inf:
        print(f"no evaluation ran before the budget ended, so nothing was written to {expert_path}: give more "
              "--minutes.", file=sys.stderr)
        return 1
    if "env_steps" not in best:  # no evaluation beat the expert that was there: it stays, and so does its record
        print(f"kept the expert in {expert_path} (return {to_beat:.1f} in experts.json): this run's best, "
              f"{run_best[0]:.1f}, did not beat it, so nothing was written. Add --replace to replace it anyway, or "
              "choose another --output.")
        return 0
    summary_path = args.output / "experts.json"
    entry = dict(best, algo=args.algo, env_kwargs=env_kwargs, seed=args.seed, train_minutes=args.minutes,
                 config=str(config), command=f"python scripts/train_experts.py {args.env_id} --algo {args.algo} "
                                             f"--minutes {args.minutes} --seed {args.seed}")
    try:  # read again: a run of another env into the same folder may have added its entry meanwhile
        summary = read_experts(summary_path)
    except ValueError as error:
        print(f"error: {error}\nThe expert is in {expert_path}; its entry, to add by hand:\n"
              f"{json.dumps({args.env_id: entry}, indent=2, default=float)}", file=sys.stderr)
        return 1
    summary[args.env_id] = entry
    atomic_write_bytes(summary_path, (json.dumps(summary, indent=2, default=float) + "\n").encode())
    print(f"best: {best['mean_return']:.1f} -> {expert_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
