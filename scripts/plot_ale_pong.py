"""Real Atari Pong's learning curves: the training games' return over games played and over wall time.

    python scripts/plot_ale_pong.py runs/bench/02-ale_seed0.json runs/bench/02-ale_seed1.json runs/bench/02-ale_seed2.json \
        runs/bench/01-ale_seed0.json --out results/02-ale_curves

Reads what ``scripts/train_pong.py`` wrote for each run (OUT.json: config, seed, history), DQN's or REINFORCE's
(dashed), and writes OUT.png (two panels: against games played, with Karpathy's reported pace marked, and against
minutes of training) and OUT.json (each run's curve, keyed ``dqn_seed0`` and so on: env steps, wall time, games,
mean return of the last 20 games), small enough to keep in results/.
"""

from __future__ import annotations

import argparse
import io
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from rlcourse.checkpoints import atomic_write_bytes  # noqa: E402

# Karpathy's "Pong from Pixels" (2016): REINFORCE, 80x80 difference frames, about 8,000 games (three nights of a
# laptop's CPU) to edge past the built-in player. The course's lesson 01 quotes the same.
KARPATHY_GAMES = 8_000
CURVE_FIELDS = ("env_steps", "wall_time_s", "games", "mean_return")


def read_run(path: Path) -> dict:
    """One run of train_pong.py: {"seed", "eval_mean", curve fields...}; a clear error if it is not one."""
    try:
        record = json.loads(Path(path).read_text())
        history = record["history"]
        # --config of train_pong.py; records written before it named its config tell REINFORCE by its config's fields
        config_name = record.get("config_name") or ("improved" if "value_baseline" in record.get("config", {}) else "dqn")
        agent = "DQN" if config_name.startswith("dqn") else "REINFORCE"
        return {"agent": agent, "seed": record["seed"], "eval_mean": record["eval_mean"],
                **{k: history[k] for k in CURVE_FIELDS}}
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, AttributeError) as error:
        raise SystemExit(f"{path} is not what scripts/train_pong.py writes (OUT.json with a history): "
                         f"{type(error).__name__}: {error}") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="OUT.json files of scripts/train_pong.py")
    parser.add_argument("--out", required=True, help="path prefix of the .png and .json written")
    args = parser.parse_args()
    runs = sorted((read_run(path) for path in args.runs), key=lambda run: (run["agent"], run["seed"]))

    figure, (by_games, by_minutes) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for run in runs:
        label = f"{run['agent']}, seed {run['seed']} (10 evaluation games: {run['eval_mean']:+.1f})"
        returns = [float("nan") if r is None else r for r in run["mean_return"]]
        style = {"label": label, "linestyle": "--" if run["agent"] == "REINFORCE" else "-"}
        by_games.plot(run["games"], returns, **style)
        by_minutes.plot([t / 60 for t in run["wall_time_s"]], returns, **style)
    by_games.axvline(KARPATHY_GAMES, color="grey", linestyle="--")
    by_games.text(KARPATHY_GAMES, -19, " Karpathy's REINFORCE:\n about even after\n ~8,000 games\n (three nights)",
                  color="grey", fontsize=8, va="bottom")
    by_games.set_xscale("log")
    by_games.set_xlim(10, 30_000)
    by_games.set_xlabel("games played (log scale)")
    by_minutes.set_xlabel("minutes of training (2-core CPU)")
    for axes in (by_games, by_minutes):
        axes.axhline(0, color="black", linewidth=0.8)
        axes.set_ylabel("mean return of the last 20 training games")
        axes.set_ylim(-21.5, 21.5)
        axes.grid(alpha=0.3)
    by_minutes.legend(loc="lower right", fontsize=8)
    agents = " and ".join(sorted({run["agent"] for run in runs}))
    figure.suptitle(f"{agents} on real Atari Pong (ALE/Pong-v5, frameskip 4, sticky actions 0.25) from pixels")
    image = io.BytesIO()
    figure.savefig(image, format="png", dpi=110)
    atomic_write_bytes(args.out + ".png", image.getvalue())
    curves = {f"{run['agent'].lower()}_seed{run['seed']}": {"eval_mean": run["eval_mean"], **{k: run[k] for k in CURVE_FIELDS[:3]},
                                 "mean_return": [None if r is None or math.isnan(r) else round(r, 2)
                                                 for r in run["mean_return"]]} for run in runs}
    atomic_write_bytes(args.out + ".json", json.dumps(curves).encode())
    print(f"wrote {args.out}.png and {args.out}.json")


if __name__ == "__main__":
    main()
