"""How far each update's KL goes past the trust region δ: the learning tests' threshold case, seeds 0, 1, 2.

PPOKFAC's KL rule adapts η so that the update's KL(π_old ‖ π_new) stays near δ, and ``kl_clip`` scales each
step's new direction to its predicted KL; heavy-ball momentum (``dampening`` 0) adds the earlier steps' directions on
top, which the clip does not see. This script runs tests/test_learning.py's threshold case (8 environments × 128 steps
per update, 40960 steps) for each setting given and prints, per seed, the mean return of the last 100 training
episodes and the updates' KL: its median over δ, the fraction of updates above 2δ (where the rule divides η) and 5δ,
and its maximum::

    python benchmarks/trust_region_kl.py --env InvertedPendulum-v5 \
        --setting 'defaults={}' --setting 'dampened={"kfac_kwargs": {"dampening": 0.9}}'
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_kfac import ACKTR, PPOKFAC

ALGOS = {"ppokfac": PPOKFAC, "acktr": ACKTR}
SEEDS = (0, 1, 2)


class UpdateKL(BaseCallback):
    """The KL of every update that took a step, as the algorithm measured it after the update (``kl_after_update``)."""

    def __init__(self) -> None:
        super().__init__()
        self.kls: list[float] = []
        self._seen = 0

    def _on_step(self) -> bool:
        return True

    def _read(self) -> None:
        if self.model._n_updates != self._seen:  # SB3 counts updates only in this private attribute
            self._seen = self.model._n_updates
            kl = self.model.kl_after_update  # type: ignore[attr-defined]
            if kl is not None:
                self.kls.append(float(kl))

    def _on_training_start(self) -> None:
        self._seen = self.model._n_updates

    # SB3 has no callback event after train(): the next rollout's start, and the end of training, follow it
    def _on_rollout_start(self) -> None:
        self._read()

    def _on_training_end(self) -> None:
        self._read()


def kl_summary(kls: list[float], delta: float) -> dict[str, float]:
    """The median of KL/δ, the fractions of updates whose KL is above 2δ and 5δ, and the largest KL (NaN where no
    update took a step).

    :param kls: the KL of each update that took a step
    :param delta: the trust region δ
    """
    values = np.asarray(kls, dtype=float)
    if not len(values):
        return dict.fromkeys(("median_over_delta", "above_2_delta", "above_5_delta", "max"), float("nan"))
    return {
        "median_over_delta": float(np.median(values) / delta),
        "above_2_delta": float(np.mean(values > 2 * delta)),
        "above_5_delta": float(np.mean(values > 5 * delta)),
        "max": float(values.max()),
    }


def run(algo: str, env_id: str, seed: int, kwargs: dict[str, Any], steps: int) -> tuple[float, dict[str, float]]:
    """One seed of the threshold case: (mean return of the last 100 training episodes, NaN where no episode ended;
    the KL summary).

    :param algo: "ppokfac" or "acktr"
    :param env_id: the environment
    :param seed: the seed
    :param kwargs: the algorithm's keyword arguments besides the case's
    :param steps: the training budget
    """
    env = make_vec_env(env_id, n_envs=8, seed=seed)
    model = ALGOS[algo]("MlpPolicy", env, n_steps=128, seed=seed, **kwargs)
    kl = UpdateKL()
    model.learn(steps, callback=kl)
    returns = [episode["r"] for episode in model.ep_info_buffer or ()]
    mean_return = float(np.mean(returns)) if returns else float("nan")
    return mean_return, kl_summary(kl.kls, float(model.adaptive_lr_kwargs["delta"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="ppokfac")
    parser.add_argument("--env", default="InvertedPendulum-v5")
    parser.add_argument("--steps", type=int, default=40960)
    parser.add_argument("--setting", action="append", required=True, help="NAME=JSON keyword arguments (repeatable)")
    args = parser.parse_args()
    settings = []
    for given in args.setting:
        name, sep, text = given.partition("=")
        if not sep:
            parser.error(f"--setting: invalid {given!r}; allowed: NAME=JSON, e.g. 'defaults={{}}'")
        settings.append((name, json.loads(text)))
    torch.set_num_threads(1)
    gym.logger.min_level = 40
    print("| setting | seed | return | median KL / δ | KL > 2δ | KL > 5δ | max KL |")
    print("|---|---|---|---|---|---|---|")
    for name, kwargs in settings:
        for seed in SEEDS:
            mean_return, kl = run(args.algo, args.env, seed, kwargs, args.steps)
            print(
                f"| {name} | {seed} | {mean_return:.1f} | {kl['median_over_delta']:.2f} | {kl['above_2_delta']:.3f} "
                f"| {kl['above_5_delta']:.3f} | {kl['max']:.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
