"""How well each way of fitting the critic follows a run's value targets, and at what cost, apart from the policy.

``record`` trains PPOKFAC (0.6.0's defaults, VecNormalize, the MuJoCo settings of ppokfac.yml) and keeps every
rollout as its buffer held it: the normalized observations and rewards, the episode starts, the last observation.
``fit`` then walks a fresh value network (SB3's MlpPolicy critic: (64, 64) tanh, orthogonal initialization) along
those rollouts, as training would: for each batch, the value targets by GAE (γ 0.99, λ 0.95) from the critic's own
values, its explained variance of them before the fit (the curves' ``explained_variance``: a critic's prediction of
a batch it has not seen) and after (``fitted_explained_variance``), and the time in the fit. The policy is the
recorded run's throughout, so only the critic differs between the ways.

    python benchmarks/critic_fit.py record --env Reacher-v5 --steps 300000 --seed 0 --out /tmp/reacher_s0.pt
    python benchmarks/critic_fit.py fit /tmp/reacher_s0.pt [--methods kfac_5 adam_10x64 ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sb3_kfac import KFACOptimizer
from sb3_kfac.common.critic import ADAM_MAX_GRAD_NORM, CRITIC_KFAC_DEFAULTS, make_critic_optimizer
from sb3_kfac.common.fisher import critic_fisher_losses

# name -> (optimizer, learning rate, epochs, samples per step (None: the whole batch), K-FAC settings over the critic's)
METHODS: dict[str, tuple[str, float, int, int | None, dict[str, Any]]] = {
    "kfac_5": ("kfac", 0.1, 5, None, {}),  # 0.6.0's critic
    "kfac_5_lr_0.3": ("kfac", 0.3, 5, None, {}),
    "kfac_5_lr_1_kl_clip_10": ("kfac", 1.0, 5, None, {"kl_clip": 10.0}),
    "kfac_5_momentum_0_lr_0.3": ("kfac", 0.3, 5, None, {"momentum": 0.0, "dampening": 0.0}),
    "kfac_5_damping_0.01": ("kfac", 0.1, 5, None, {"damping": 0.01}),
    "kfac_5_damping_0.001": ("kfac", 0.1, 5, None, {"damping": 0.001}),
    "kfac_5_weight_decay_0": ("kfac", 0.1, 5, None, {"weight_decay": 0.0}),
    "kfac_10": ("kfac", 0.1, 10, None, {}),
    "kfac_25": ("kfac", 0.1, 25, None, {}),  # the ACKTR code's step count
    "kfac_5x512": ("kfac", 0.1, 5, 512, {}),
    "adam_10x64": ("adam", 3e-4, 10, 64, {}),  # PPOSGD's
    "adam_5x128": ("adam", 3e-4, 5, 128, {}),
    "adam_2x256_lr_1e-3": ("adam", 1e-3, 2, 256, {}),
    "adam_5x256_lr_1e-3": ("adam", 1e-3, 5, 256, {}),
    "adam_10x256_lr_1e-3": ("adam", 1e-3, 10, 256, {}),
    "adam_10x256_lr_2e-3": ("adam", 2e-3, 10, 256, {}),
    "adam_10x512_lr_1e-3": ("adam", 1e-3, 10, 512, {}),
    "adam_10x512_lr_2e-3": ("adam", 2e-3, 10, 512, {}),
    "adam_5x512_lr_3e-3": ("adam", 3e-3, 5, 512, {}),
}


def record(env_id: str, steps: int, seed: int, out: Path) -> None:
    """Train PPOKFAC at 0.6.0's defaults and save every rollout as its buffer held it."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_kfac import PPOKFAC

    env = VecNormalize(make_vec_env(env_id, n_envs=1, seed=seed), gamma=0.99)
    rollouts: list[dict[str, Any]] = []

    class Keep(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            buffer = self.model.rollout_buffer
            rollouts.append(
                dict(
                    obs=buffer.observations[:, 0].copy(),
                    rewards=buffer.rewards[:, 0].copy(),
                    starts=buffer.episode_starts[:, 0].copy(),
                    last_obs=self.model._last_obs[0].copy(),  # type: ignore[index]
                    last_done=float(self.model._last_episode_starts[0]),  # type: ignore[index]
                )
            )

    # 0.6.0's defaults, spelled out: the critic by its own K-FAC, GAE's λ 0.95
    model = PPOKFAC(
        "MlpPolicy", env, n_steps=2048, learning_rate=0.03, seed=seed, device="cpu", critic_fit="kfac", gae_lambda=0.95
    )
    model.learn(steps, callback=Keep())
    torch.save(rollouts, out)
    print(f"{len(rollouts)} rollouts of {env_id} (seed {seed}) in {out}")


def value_network(obs_dim: int, seed: int) -> nn.Sequential:
    """SB3's MlpPolicy critic: (64, 64) tanh, orthogonal initialization with gains √2 and 1 (its value head)."""
    torch.manual_seed(seed)
    net = nn.Sequential(nn.Linear(obs_dim, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 1))
    for layer, gain in ((net[0], np.sqrt(2)), (net[2], np.sqrt(2)), (net[4], 1.0)):
        nn.init.orthogonal_(layer.weight, gain)
        nn.init.zeros_(layer.bias)
    return net


def gae_returns(
    values: np.ndarray,
    last_value: float,
    rewards: np.ndarray,
    starts: np.ndarray,
    last_done: float,
    gamma: float = 0.99,
    lam: float = 0.95,
) -> np.ndarray:
    """The value targets of one rollout, as SB3's RolloutBuffer.compute_returns_and_advantage computes them."""
    advantages = np.zeros(len(rewards))
    running = 0.0
    for t in reversed(range(len(rewards))):
        not_done, next_value = (1.0 - last_done, last_value) if t == len(rewards) - 1 else (1.0 - starts[t + 1], values[t + 1])
        delta = rewards[t] + gamma * next_value * not_done - values[t]
        running = delta + gamma * lam * not_done * running
        advantages[t] = running
    return advantages + values


def explained(pred: np.ndarray, target: np.ndarray) -> float:
    return float(1.0 - np.var(target - pred) / np.var(target))


def follow(rollouts: list[dict[str, Any]], method: str, seed: int = 0) -> dict[str, float]:
    """A fresh critic fitted by ``method`` along the rollouts: the medians over their last two thirds of its explained
    variance of each new batch (before the fit) and of the batch it was fitted to, and the mean time of a fit."""
    kind, lr, epochs, batch_size, kfac_kwargs = METHODS[method]
    net = value_network(rollouts[0]["obs"].shape[1], seed)
    # the package's critic optimizers, over a bare value network in place of a policy
    optimizer = make_critic_optimizer(net, kind, list(net.parameters()), lr, {**CRITIC_KFAC_DEFAULTS, **kfac_kwargs})  # type: ignore[arg-type]
    generator = torch.Generator().manual_seed(seed)
    new, fitted, seconds = [], [], 0.0
    for rollout in rollouts:
        obs = torch.as_tensor(rollout["obs"], dtype=torch.float32)
        with torch.no_grad():
            values = net(obs).flatten().numpy()
            last_value = net(torch.as_tensor(rollout["last_obs"], dtype=torch.float32)[None]).item()
        targets = gae_returns(values, last_value, rollout["rewards"], rollout["starts"], rollout["last_done"])
        new.append(explained(values, targets))
        returns = torch.as_tensor(targets, dtype=torch.float32)
        start = time.perf_counter()
        for _ in range(epochs):
            order = torch.randperm(len(returns), generator=generator)
            for rows in [order] if batch_size is None else order.split(batch_size):
                if isinstance(optimizer, KFACOptimizer):
                    with optimizer.record_curvature() as curvature:
                        predicted = net(obs[rows]).flatten()
                        curvature.backward(critic_fisher_losses(predicted).mean(), retain_graph=True)
                else:
                    predicted = net(obs[rows]).flatten()
                loss = F.mse_loss(returns[rows], predicted)
                optimizer.zero_grad()
                loss.backward()
                if kind == "adam":
                    torch.nn.utils.clip_grad_norm_(net.parameters(), ADAM_MAX_GRAD_NORM)  # as fit_critic does
                optimizer.step()
        seconds += time.perf_counter() - start
        with torch.no_grad():
            fitted.append(explained(net(obs).flatten().numpy(), targets))
    tail = len(rollouts) // 3
    return dict(new=float(np.median(new[tail:])), fitted=float(np.median(fitted[tail:])), ms=1000 * seconds / len(rollouts))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    rec = commands.add_parser("record", help="train PPOKFAC and keep its rollouts")
    rec.add_argument("--env", default="Reacher-v5")
    rec.add_argument("--steps", type=int, default=300_000)
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--out", type=Path, required=True)
    fit = commands.add_parser("fit", help="fit a fresh critic along recorded rollouts, each way")
    fit.add_argument("rollouts", type=Path)
    fit.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.command == "record":
        record(args.env, args.steps, args.seed, args.out)
        return
    rollouts = torch.load(args.rollouts, weights_only=False)
    print(f"{len(rollouts)} rollouts in {args.rollouts}")
    print("| critic fit | explained variance of the new batch | of the fitted batch | ms per fit |")
    print("|---|---|---|---|")
    for method in args.methods:
        result = follow(rollouts, method)
        print(f"| {method} | {result['new']:.3f} | {result['fitted']:.3f} | {result['ms']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
