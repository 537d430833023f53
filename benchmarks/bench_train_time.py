"""Time in ``train()`` per iteration: PPOKFAC against PPOSGD on Hopper-v5, at the defaults and the report's settings.

The report (Sec. 4.4) says K-FAC optimizes faster because PPOKFAC needs 2 updates per batch (2 epochs of the
whole 2048-sample batch) where PPOSGD needs 320 (10 epochs of 32 minibatches of 64). Both algorithms learn in
this process on one torch thread, alternating one iteration (2048 steps) each, so that drifts of the machine
hit both; only ``train()`` is timed (rollouts excluded). ACKTR (1 K-FAC update per batch) is timed too. PPOKFAC
and ACKTR run twice: at their defaults (the critic fitted apart, 5 K-FAC steps per batch) and with
``report_settings()`` (the report's joint critic).

    python benchmarks/bench_train_time.py [--iterations 20] [--env Hopper-v5]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD, report_settings


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def timed_train(model) -> list[float]:
    """Wrap ``model.train`` so that each call's wall time is appended to the returned list."""
    times: list[float] = []
    train = model.train

    def wrapper() -> None:
        start = time.perf_counter()
        train()
        times.append(time.perf_counter() - start)

    model.train = wrapper
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=20, help="timed iterations per algorithm")
    parser.add_argument("--warmup", type=int, default=2, help="untimed iterations first")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)

    models = {}
    settings = {
        "PPOKFAC": (PPOKFAC, {}),
        "PPOKFAC-report": (PPOKFAC, report_settings()),
        "PPOSGD": (PPOSGD, {}),
        "ACKTR": (ACKTR, {}),
        "ACKTR-report": (ACKTR, report_settings()),
    }
    for name, (cls, kwargs) in settings.items():
        env = VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed))
        models[name] = cls("MlpPolicy", env, seed=args.seed, **kwargs)
    times = {name: timed_train(model) for name, model in models.items()}
    for i in range(args.warmup + args.iterations):
        for model in models.values():
            model.learn(model.n_steps, reset_num_timesteps=i == 0)
        if i == args.warmup - 1:
            for series in times.values():
                series.clear()

    print(f"machine: {cpu_name()}, {os.cpu_count()} cores, torch {torch.__version__}, 1 thread")
    print(f"{args.env}, 2048 steps per iteration, {args.iterations} timed iterations after {args.warmup} warm-up ones")
    updates = {
        "PPOKFAC": "2 + 5 critic K-FAC steps",
        "PPOKFAC-report": "2 joint K-FAC steps",
        "PPOSGD": "320 Adam steps on 64",
        "ACKTR": "1 + 5 critic K-FAC steps",
        "ACKTR-report": "1 joint K-FAC step",
    }
    medians = {name: statistics.median(series) for name, series in times.items()}
    print(f"{'algorithm':<15} {'updates per iteration':<26} {'train() median':>15} {'min':>9} {'max':>9} {'total':>9}")
    for name, series in times.items():
        print(
            f"{name:<15} {updates[name]:<26} {1e3 * medians[name]:>12.1f} ms {1e3 * min(series):>6.1f} ms "
            f"{1e3 * max(series):>6.1f} ms {sum(series):>7.2f} s"
        )
    for name in ("PPOKFAC", "PPOKFAC-report", "ACKTR", "ACKTR-report"):
        print(f"ratio {name}/PPOSGD (medians): {medians[name] / medians['PPOSGD']:.3f}")


if __name__ == "__main__":
    main()
