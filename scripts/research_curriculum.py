"""Lesson 04's curriculum on env-step budgets, with evaluations along the way (the research of issue 24).

    python scripts/research_curriculum.py runs/research/s100 --seed 100
    python scripts/research_curriculum.py runs/research/s100_no_floor --seed 100 --hard-steps 4000000 --min-std 0 \
        --from-default runs/research/s100/default_agent.pt

The defaults are the lesson's settings. The default level trains for ``--default-steps`` (the learning rate
decays over them as over the lesson's wall time), then the lesson's hard stage: the agent widened to the
stalled input (``ppo.with_new_inputs``) trains on the hard level for ``--hard-steps`` with seed + 1. Every
``--evals``-th of a stage, the deterministic policy is evaluated on the lesson's 500 unseen layouts (seeds
from 100000). Steps budgets make the numbers independent of the machine's speed and of other jobs, so two runs
can share the cores. Writes ``result.json`` (the evaluations, the policy's log std along the way, a thinned
history, after every evaluation) and the two agents under the output folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import torch

import rlcourse  # noqa: F401  (MUJOCO_GL first)
from rlcourse.algos import ppo
from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.envs.diff_drive_nav import DiffDriveNavVectorEnv
from rlcourse.evaluation import evaluate_vector_env

EVAL_SEED, EVAL_EPISODES = 100_000, 500  # the lesson's unseen layouts
HISTORY_KEYS = ("env_steps", "wall_time_s", "success_rate", "mean_return", "entropy", "approx_kl",
                "learning_rate", "explained_variance")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="folder for result.json and the agents")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--default-steps", type=int, default=4_000_000)
    parser.add_argument("--hard-steps", type=int, default=2_000_000)
    parser.add_argument("--ent-coef", type=float, default=0.005, help="the entropy bonus (the lesson's: 0.005)")
    parser.add_argument("--hard-ent-coef", type=float, default=0.01,
                        help="the hard stage's entropy bonus (the lesson's: 0.01)")
    parser.add_argument("--restart-std", type=float, default=None,
                        help="hard stage: raise the policy's std to at least this first")
    parser.add_argument("--min-std", type=float, default=0.2,
                        help="hard stage: PPOConfig.min_std, a floor under the policy's std (the lesson's: 0.2; "
                             "0: none)")
    parser.add_argument("--target-kl", type=float, default=None,
                        help="hard stage: PPOConfig.target_kl (stop an update's epochs when the KL passes it)")
    parser.add_argument("--evals", type=int, default=4, help="evaluations per stage")
    parser.add_argument("--from-default", type=Path, help="skip the default stage: continue this agent")
    parser.add_argument("--threads", type=int, default=1, help="physics threads per vector env")
    args = parser.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    config = ppo.PPOConfig(num_envs=64, num_steps=64, num_minibatches=8, ent_coef=args.ent_coef)
    hard_config = dataclasses.replace(config, ent_coef=args.hard_ent_coef, min_std=args.min_std or None,
                                      target_kl=args.target_kl)
    record: dict = {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                    "config": str(config), "hard_config": str(hard_config)}

    def save() -> None:
        atomic_write_bytes(args.out / "result.json", json.dumps(record, indent=1).encode())

    def evaluate(envs, agent) -> dict:
        result = evaluate_vector_env(envs, agent.policy, episodes=EVAL_EPISODES, seed=EVAL_SEED)
        return {"success": result.success_rate, "collisions": result.collision_rate}

    def stage(name: str, config, envs, eval_envs, seed: int, steps: int, agent):
        marks = [round(steps * k / args.evals) for k in range(1, args.evals + 1)]
        evaluations, log_std, start = [], [], time.time()

        def callback(history, current) -> None:
            log_std.append([history.env_steps[-1], *current.actor_log_std.detach().tolist()])
            while marks and history.env_steps[-1] >= marks[0]:
                marks.pop(0)
                evaluations.append(evaluate(eval_envs, current) | {"env_steps": history.env_steps[-1],
                                                                   "wall_s": round(time.time() - start)})
                print(name, evaluations[-1], "std", [round(math.exp(x), 3) for x in log_std[-1][1:]], flush=True)
                record[name] = {"evals": evaluations, "log_std": log_std[::10]}
                save()

        agent, history = ppo.train(envs, config, seed=seed, max_env_steps=steps, agent=agent, callback=callback,
                                   progress=False)
        kept = history.as_dict()
        record[name] = {"evals": evaluations, "log_std": log_std[::10],
                        "history": {key: kept[key][::5] for key in HISTORY_KEYS},
                        "env_steps_per_s": round(history.env_steps[-1] / (time.time() - start))}
        save()
        return agent

    if args.from_default:
        agent = ppo.load_agent(args.from_default)
    else:
        agent = stage("default", config, DiffDriveNavVectorEnv(64, nthread=args.threads),
                      DiffDriveNavVectorEnv(50, nthread=args.threads), args.seed, args.default_steps, None)
        ppo.save_agent(agent, args.out / "default_agent.pt")
    record["hard_zero_shot"] = evaluate(DiffDriveNavVectorEnv(50, nthread=args.threads, level="hard"), agent)
    save()
    widened = ppo.with_new_inputs(agent, mean=[0.1], var=[0.05])  # as the lesson's section 9
    if args.restart_std is not None:
        with torch.no_grad():
            widened.actor_log_std.clamp_(min=math.log(args.restart_std))
    hard_kwargs = dict(nthread=args.threads, level="hard", stall_input=True)
    hard = stage("hard", hard_config, DiffDriveNavVectorEnv(64, **hard_kwargs),
                 DiffDriveNavVectorEnv(50, **hard_kwargs), args.seed + 1, args.hard_steps, widened)
    ppo.save_agent(hard, args.out / "hard_agent.pt")


if __name__ == "__main__":
    main()
