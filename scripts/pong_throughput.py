"""How fast real Atari Pong steps on this machine, and where an agent's time goes (issue 21's research).

    python scripts/pong_throughput.py --seconds 10 --out /tmp/pong_throughput.json

Measures agent steps per second (4 frames each, ALE/Pong-v5's settings) of:

* ale-py's C++ vector env (:func:`rlcourse.envs.atari.make_pong_vector_env`) with 1 and 2 threads;
* Gymnasium's ``SyncVectorEnv`` and ``AsyncVectorEnv`` (2 processes) of ``ALE/Pong-v5``;
* the C++ vector env with the course's Pong preprocessing and one forward pass of lesson 01's network
  per step (the agent's acting loop without learning), sparse inputs as the trainers compute them.

Random actions (UP or DOWN) throughout. Run it with nothing else on the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np
import torch

from rlcourse.algos import policy_gradient as pg
from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.envs.atari import _without_banner, make_ale, make_pong_vector_env


def steps_per_second(step, num_envs: int, seconds: float) -> float:
    """Calls ``step()`` (one step of ``num_envs`` games) for about ``seconds``; agent steps per second."""
    step()  # warm up
    start, calls = time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        step()
        calls += 1
    return calls * num_envs / (time.perf_counter() - start)


def vector_env(num_envs: int, threads: int, seconds: float, rng: np.random.Generator, agent: bool = False) -> float:
    envs = make_pong_vector_env(num_envs, num_threads=threads)
    envs.reset(seed=0)
    config = pg.TrainConfig(game="ale_pong", num_envs=num_envs)
    inputs = pg.PongInputs(config.input_kind, num_envs, config.block_sizes)
    policy = pg.make_policy(config)
    screens = [None]

    def step() -> None:
        if agent:
            frames = list(screens[0][:, 0]) if screens[0] is not None else None
            if frames is not None:
                with torch.no_grad():
                    logits, _ = policy.forward_sparse(*pg.sparse_batch(*inputs(frames), num_rows=num_envs))
                pg.sample_actions(logits)
        screens[0] = envs.step(rng.integers(2, 4, size=num_envs).astype(np.int64))[0]

    try:
        return steps_per_second(step, num_envs, seconds)
    finally:
        envs.close()


def gymnasium_vector_env(num_envs: int, asynchronous: bool, seconds: float, rng: np.random.Generator) -> float:
    make = [lambda: make_ale("ALE/Pong-v5") for _ in range(num_envs)]
    with _without_banner():
        envs = gym.vector.AsyncVectorEnv(make) if asynchronous else gym.vector.SyncVectorEnv(make)
    envs.reset(seed=0)
    try:
        return steps_per_second(lambda: envs.step(rng.integers(2, 4, size=num_envs)), num_envs, seconds)
    finally:
        envs.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0, help="how long each measurement runs")
    parser.add_argument("--envs", type=int, nargs="+", default=[8, 16, 32], help="games side by side")
    parser.add_argument("--out", help="also write the numbers to this JSON file")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    rows = []
    for num_envs in args.envs:
        for name, measure in (
            ("ale-py vector env, 1 thread", lambda n: vector_env(n, 1, args.seconds, rng)),
            ("ale-py vector env, 2 threads", lambda n: vector_env(n, 2, args.seconds, rng)),
            ("gymnasium SyncVectorEnv", lambda n: gymnasium_vector_env(n, False, args.seconds, rng)),
            ("gymnasium AsyncVectorEnv (one process per game)", lambda n: gymnasium_vector_env(n, True, args.seconds, rng)),
            ("ale-py, 2 threads + preprocessing + network forward", lambda n: vector_env(n, 2, args.seconds, rng, agent=True)),
        ):
            rate = measure(num_envs)
            rows.append({"what": name, "num_envs": num_envs, "agent_steps_per_s": round(rate)})
            print(f"{num_envs:3d} games  {rate:8.0f} agent steps/s  {name}", flush=True)
    if args.out:
        record = {"rows": rows, "seconds_each": args.seconds, "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                  "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        atomic_write_bytes(args.out, json.dumps(record, indent=1).encode())


if __name__ == "__main__":
    main()
