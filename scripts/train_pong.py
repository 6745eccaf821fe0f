"""Train a REINFORCE or a DQN agent on rlcourse/PixelPong-v0 and evaluate it over 10 games.

    python scripts/train_pong.py --config improved --seed 0 --minutes 20 --out /tmp/pong/run0
    python scripts/train_pong.py --config dqn --seed 0 --env-steps 2000000 --minutes 60 --out /tmp/pong/dqn0
    python scripts/train_pong.py --config dqn --set game="'ale_pong'" --set num_workers=2 --set "block_sizes=(1, 2, 4, 8)" --minutes 60 --out runs/ale_pong/run0

Writes OUT.pt (the weights) every ``--checkpoint-minutes`` of training and at its end, then OUT.json (config,
history, evaluation returns, wall time, env steps). Stopped early, continue from the last weights with
``--resume OUT.pt`` (the weights only: a resumed DQN refills its replay memory and explores at its final epsilon), and a
budget of its own: give ``--minutes`` the time still wanted. Resumed in place (the same ``--out``), the earlier run's
OUT.json is kept inside the new one (``earlier_runs``). An ``--out`` that holds another run's files is refused unless
``--overwrite`` says to replace them, so an hour of training is never lost to a command typed twice, and while a run
goes on it holds OUT.lock, so a second run given the same ``--out`` at the same time refuses at once. With
``--record NAME`` it also writes a benchmark record ``NAME_seed<seed>.json`` into the results folder
(``rlcourse.record_result``; the benchmark's entries ``01-ale`` and ``02-ale`` run this script so).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from rlcourse.algos import dqn
from rlcourse.algos import policy_gradient as pg
from rlcourse.checkpoints import (
    CheckpointError,
    OutputInUseError,
    PeriodicCheckpoint,
    atomic_write_bytes,
    refuse_earlier_run,
    run_lock,
)
from rlcourse.evaluation import time_to_target
from rlcourse.results import record_result

# --config NAME -> (the algorithm's module, its config, how to save what it trained, how to load it back)
CONFIGS = {
    "plain": (pg, pg.TrainConfig.plain, pg.save_policy, pg.load_policy),
    "improved": (pg, pg.TrainConfig, pg.save_policy, pg.load_policy),
    "dqn": (dqn, dqn.DQNConfig, dqn.save_q_network, dqn.load_q_network),
    "dqn-plain": (dqn, dqn.DQNConfig.plain, dqn.save_q_network, dqn.load_q_network),
}


def parse_overrides(items: list[str], config_class: type = pg.TrainConfig) -> dict[str, object]:
    """``["learning_rate=3e-4", ...]`` -> ``{"learning_rate": 0.0003, ...}``: the config's fields, Python literals only.

    The values are read with ``ast.literal_eval`` (numbers, strings, tuples, True/False/None),
    never run as code.
    """
    fields = {f.name for f in dataclasses.fields(config_class)}
    changes = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"--set {item!r}: write NAME=VALUE, e.g. --set learning_rate=3e-4")
        if name not in fields:
            raise ValueError(f"--set {item!r}: {config_class.__name__} has no field {name!r} (fields: {', '.join(sorted(fields))})")
        try:
            changes[name] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            raise ValueError(f"--set {item!r}: {value!r} is not a Python literal (a number, True/False/None, "
                             f"a tuple, or text in quotes such as {name}='adam')") from None
    return changes


def check_out(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[dict]:
    """Refuse an ``--out`` that holds an earlier run's files, unless ``--overwrite`` or resuming that run in place.

    Returns the earlier runs' records to keep in the new OUT.json: resumed in place, the earlier OUT.json (and the
    runs it kept) come first; otherwise none.
    """
    weights, record = Path(args.out + ".pt"), Path(args.out + ".json")
    in_place = args.resume is not None and Path(args.resume).resolve() == weights.resolve()
    if not in_place and not args.overwrite:
        try:
            refuse_earlier_run(f"--out {args.out}", (weights, record), instead="another --out",
                               resume=f"--resume {weights} --out {args.out}")
        except OutputInUseError as error:
            parser.error(str(error))
    if not in_place or not record.exists():
        return []
    try:
        earlier = json.loads(record.read_text())
        runs = earlier.pop("earlier_runs", None) or []
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as error:
        parser.error(f"--out {args.out}: {record} is not this script's record ({type(error).__name__}: {error}); "
                     "move it away to keep it, or add --overwrite to replace it.")
    return [*runs, earlier]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", choices=tuple(CONFIGS), default="improved")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--minutes", type=float, default=20.0, help="wall-time budget of the training")
    parser.add_argument("--env-steps", type=int, default=None, help="env-step budget (instead of / as well as minutes)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--eval-games", type=int, default=10)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a field of the config, e.g. --set learning_rate=3e-4 (Python literal)")
    parser.add_argument("--out", required=True, help="path prefix of the .json and .pt written")
    parser.add_argument("--checkpoint-minutes", type=float, default=5.0,
                        help="save the weights to OUT.pt every this many minutes of training (default 5)")
    parser.add_argument("--resume", metavar="WEIGHTS", default=None,
                        help="start from these weights (an OUT.pt of an earlier run with the same --config)")
    parser.add_argument("--record", metavar="NAME", default=None,
                        help="also write the benchmark record NAME_seed<seed>.json into the results folder "
                             "(RLCOURSE_RESULTS_DIR, else runs/results/; the benchmark sets it to results/), "
                             "e.g. --record 02-ale")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files of an earlier run at --out (otherwise refused, unless resuming it)")
    args = parser.parse_args()
    if args.eval_games < 1:
        parser.error(f"--eval-games must be at least 1, got {args.eval_games}")
    if not args.checkpoint_minutes > 0:
        parser.error(f"--checkpoint-minutes must be more than 0, got {args.checkpoint_minutes}")

    torch.set_num_threads(args.threads)
    make_config = CONFIGS[args.config][1]
    config_class = make_config if isinstance(make_config, type) else make_config.__self__
    try:
        config = make_config(**parse_overrides(args.set, config_class))
    except ValueError as error:
        parser.error(str(error))
    try:  # held while it runs: a second run given the same --out at the same time refuses at once
        with run_lock(args.out + ".lock", f"--out {args.out}"):
            train_and_record(parser, args, config)
    except OutputInUseError as error:
        parser.error(str(error))


def train_and_record(parser: argparse.ArgumentParser, args: argparse.Namespace, config) -> None:
    """Train ``config`` as the command line says, evaluate, and write OUT.pt, OUT.json (and the record)."""
    algorithm, _, save, load = CONFIGS[args.config]
    earlier_runs = check_out(parser, args)
    start_from = {}
    if args.resume:
        try:
            network = load(args.resume, actions=config.actions)
        except CheckpointError as error:
            parser.error(f"--resume {args.resume}: {error}")
        start_from = {"q_network": network} if algorithm is dqn else {"policy": network}
        if algorithm is dqn:  # a trained Q-network needs no exploring from scratch
            config = dataclasses.replace(config, epsilon_start=config.epsilon_end)
    print(config, flush=True)

    saver = PeriodicCheckpoint(args.out + ".pt", every_seconds=args.checkpoint_minutes * 60, save=save)
    start = time.perf_counter()
    policy, history = algorithm.train(
        config, seed=args.seed, max_seconds=args.minutes * 60, max_env_steps=args.env_steps,
        progress=False, log_every_seconds=30, callback=saver, **start_from,
    )
    train_seconds = time.perf_counter() - start
    saver.save_now(policy)
    eval_start = time.perf_counter()
    returns = algorithm.evaluate(policy, config, games=args.eval_games)
    eval_seconds = time.perf_counter() - eval_start
    print(f"eval over {len(returns)} games: mean {np.mean(returns):.2f} returns {returns} "
          f"(train {train_seconds:.0f}s, {history.env_steps[-1] if history.env_steps else 0} steps; "
          f"eval {eval_seconds:.0f}s)", flush=True)
    record = {
        "config_name": args.config, "config": dataclasses.asdict(config), "seed": args.seed, "train_seconds": train_seconds,
        "env_steps": history.env_steps[-1] if history.env_steps else 0,
        "eval_returns": returns, "eval_mean": float(np.mean(returns)), "eval_seconds": eval_seconds,
        "history": history.as_dict(), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "torch_threads": args.threads, "resumed_from": args.resume, "earlier_runs": earlier_runs,
    }
    atomic_write_bytes(args.out + ".json", json.dumps(record).encode())
    if args.record:
        # time to target: the first history row at which the last 20 training games' mean return was 0 or more
        to_target = time_to_target(history.env_steps, history.wall_time_s, history.mean_return, 0.0,
                                   name="training games: mean return of the last 20")
        path = record_result(args.record, seed=args.seed, env_steps=record["env_steps"], wall_time_s=train_seconds,
                             eval_return=record["eval_mean"], eval_games=len(returns),
                             training_return=history.mean_return[-1] if history.mean_return else float("nan"),
                             games=history.games[-1] if history.games else 0, game=config.game,
                             config_name=args.config, **to_target.record_fields())
        print(f"record: {path}", flush=True)

if __name__ == "__main__":
    main()
