"""Throughput of data-parallel training: environment steps per second and train() per update at 1 and 2 ranks.

Each setting trains on Hopper-v5 (VecNormalize, one environment and one torch thread per rank) for the same
number of steps per rank: 1 rank is a plain process (``distributed=False``), 2 ranks run under torchrun on gloo.
Steps per second count every rank's steps; an update on 2 ranks uses twice the samples. Run it on a quiet
machine: the ranks share its cores.

    python benchmarks/bench_distributed.py --timesteps 20480
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ALGOS = ("ppokfac", "pposgd")


def worker(algo: str, timesteps: int, out: str) -> None:
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_kfac import PPOKFAC, PPOSGD

    torch.set_num_threads(1)
    distributed = int(os.environ.get("WORLD_SIZE", "1")) > 1
    cls = {"ppokfac": PPOKFAC, "pposgd": PPOSGD}[algo]
    model = cls("MlpPolicy", VecNormalize(make_vec_env("Hopper-v5", n_envs=1)), seed=0, distributed=distributed)
    train, spent = model.train, [0.0]

    def timed() -> None:
        began = time.perf_counter()
        train()
        spent[0] += time.perf_counter() - began

    model.train = timed  # type: ignore[method-assign]
    began = time.perf_counter()
    model.learn(timesteps)
    wall = time.perf_counter() - began
    iterations = model.num_timesteps // model.n_steps
    if model.distributed is None or model.distributed.is_main:
        world = 1 if model.distributed is None else model.distributed.world_size
        result = {"world": world, "steps": model.num_timesteps * world, "wall": wall}
        Path(out).write_text(json.dumps({**result, "train_per_update": spent[0] / iterations}))
    if model.distributed is not None:
        torch.distributed.barrier()  # no rank tears gloo down while another still talks to it
        torch.distributed.destroy_process_group()


def run(algo: str, world: int, timesteps: int) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "result.json")
        script = [str(Path(__file__).resolve()), "--worker", algo, "--timesteps", str(timesteps), "--out", out]
        launcher = [sys.executable] if world == 1 else [sys.executable, "-m", "torch.distributed.run", "--standalone"]
        launcher += [] if world == 1 else [f"--nproc_per_node={world}"]
        done = subprocess.run([*launcher, *script], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{algo} on {world} rank(s) failed ({done.returncode}):\n{done.stderr[-4000:]}")
        return json.loads(Path(out).read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=20480, help="steps per rank")
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--worker", choices=ALGOS, help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.timesteps, args.out)
        return
    print(f"machine: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    print(f"Hopper-v5, {args.timesteps} steps per rank, one environment and one torch thread per rank\n")
    print("| algorithm | ranks | steps/s (all ranks) | ratio to 1 rank | train() per update (s) | ratio to 1 rank |")
    print("|---|---|---|---|---|---|")
    for algo in args.algos:
        results = [run(algo, world, args.timesteps) for world in (1, 2)]
        base = results[0]
        for r in results:
            rate, base_rate = r["steps"] / r["wall"], base["steps"] / base["wall"]
            print(
                f"| {algo} | {r['world']} | {rate:.0f} | {rate / base_rate:.2f} | {r['train_per_update']:.3f} | "
                f"{r['train_per_update'] / base['train_per_update']:.2f} |"
            )


if __name__ == "__main__":
    main()
