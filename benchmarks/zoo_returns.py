"""Final returns of the runs in an rl-zoo3 log folder (what `sb3-kfac train -f FOLDER` wrote).

For each run: the algorithm, env, seed, timesteps, and the mean return of the last 100 training episodes
(the report's measure), read from the run's Monitor files. Then one line per algorithm and env with the
mean and the range over its runs.

    python benchmarks/zoo_returns.py logs/
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml


def run_summary(run: Path) -> dict | None:
    """Algorithm, env, seed, timesteps and final return of one run folder, or None if it has no episodes."""
    episodes = []  # (end time, return, length) over every environment's Monitor file
    for monitor in run.glob("*.monitor.csv"):
        with open(monitor) as file:
            header = json.loads(file.readline()[1:])
            episodes += [(header["t_start"] + float(row["t"]), float(row["r"]), int(row["l"])) for row in csv.DictReader(file)]
    if not episodes:
        return None
    episodes.sort()
    (args_path,) = run.glob("*/args.yml")  # rl-zoo3 keeps a run's settings in <run>/<env id>/
    with open(args_path) as file:
        args = yaml.load(file, Loader=yaml.UnsafeLoader)
    env_id = args["env"]
    return {
        "algo": run.parent.name,
        "env": env_id,
        "seed": args["seed"],
        "timesteps": sum(length for _, _, length in episodes),
        "final_return": float(np.mean([r for _, r, _ in episodes[-100:]])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path, help="the rl-zoo3 log folder (-f of sb3-kfac train)")
    args = parser.parse_args()
    runs = [s for run in sorted(args.folder.glob("*/*_*")) if run.is_dir() and (s := run_summary(run))]
    print("| algo | env | seed | timesteps (finished episodes) | mean return, last 100 episodes |")
    print("|---|---|---|---|---|")
    groups: dict[tuple[str, str], list[float]] = defaultdict(list)
    for s in runs:
        print(f"| {s['algo']} | {s['env']} | {s['seed']} | {s['timesteps']} | {s['final_return']:.1f} |")
        groups[s["algo"], s["env"]].append(s["final_return"])
    print("\n| algo | env | runs | mean | min | max |\n|---|---|---|---|---|---|")
    for (algo, env), values in sorted(groups.items(), key=lambda item: (item[0][1], item[0][0])):
        print(f"| {algo} | {env} | {len(values)} | {np.mean(values):.1f} | {min(values):.1f} | {max(values):.1f} |")


if __name__ == "__main__":
    main()
