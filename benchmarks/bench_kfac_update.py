"""One K-FAC update against one Adam update on the same batch through SB3's MlpPolicy: for Hopper-v5 ((64, 64)
networks), and with ``--policies hopper humanoid`` also for Humanoid-v5 with (256, 256) ones, one after the other.

A K-FAC update is: one forward pass, the Fisher loss's backward inside ``record_curvature`` (sampled actions,
Gauss-Newton critic, per-sample log_std), the PPO loss's backward, and ``step()``; its eigendecompositions,
refreshed every ``inv_update_freq`` steps, are amortized by timing many consecutive updates. An Adam update
is SB3 PPO's: one forward pass, the same loss's backward, gradient-norm clipping and ``Adam.step()``. Both
run in this process, on one torch thread, interleaved in rounds so that drifts of the machine hit both.
It also prints the time of each phase of both updates (fastest round), which is where the docs' table comes from.

    python benchmarks/bench_kfac_update.py [--batch 2048] [--rounds 15] [--updates 30] [--policies hopper humanoid]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from torch.utils.flop_counter import FlopCounterMode

from sb3_kfac import KFACOptimizer
from sb3_kfac.common.fisher import policy_forward, sampled_fisher_losses


class PhaseClock:
    """Wall time per named phase of an update, accumulated between ``reset()`` calls."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = {}
        self.last = 0.0

    def reset(self) -> None:
        self.totals = {}

    def start(self) -> None:
        self.last = time.perf_counter()

    def tick(self, phase: str) -> None:
        now = time.perf_counter()
        self.totals[phase] = self.totals.get(phase, 0.0) + now - self.last
        self.last = now


def ppo_loss(distribution, values, actions, old_log_prob, advantages, returns, clip_range=0.2):
    ratio = torch.exp(distribution.log_prob(actions) - old_log_prob)
    policy_loss = -torch.min(advantages * ratio, advantages * ratio.clamp(1 - clip_range, 1 + clip_range)).mean()
    return policy_loss + 0.5 * (returns - values).pow(2).mean()


# name -> (environment, hidden sizes of actor and critic; Hopper's: SB3's default)
POLICIES: dict[str, tuple[str, list[int]]] = {"hopper": ("Hopper-v5", [64, 64]), "humanoid": ("Humanoid-v5", [256, 256])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch", type=int, default=2048)
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds; the median is reported")
    parser.add_argument("--updates", type=int, default=30, help="updates per round (a multiple of inv_update_freq)")
    parser.add_argument("--inv-update-freq", type=int, default=10)
    parser.add_argument("--policies", nargs="+", default=["hopper"], choices=sorted(POLICIES))
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, 1 thread"
    )
    for name in args.policies:
        compare(*POLICIES[name], args)


def compare(env_id: str, net_arch: list[int], args: argparse.Namespace) -> None:
    """Time Adam's and K-FAC's updates of one policy, interleaved, and print their medians, ratio and phases."""
    torch.manual_seed(0)
    env = gym.make(env_id)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    batch = {
        "obs": torch.randn(args.batch, obs_dim),
        "actions": torch.randn(args.batch, act_dim),
        "old_log_prob": -torch.rand(args.batch) * 3,
        "advantages": torch.randn(args.batch),
        "returns": torch.randn(args.batch),
    }

    arch = {"policy_kwargs": dict(net_arch=dict(pi=net_arch, vf=net_arch))}
    adam_policy = PPO("MlpPolicy", env, device="cpu", seed=0, **arch).policy
    kfac_policy = PPO("MlpPolicy", env, device="cpu", seed=0, **arch).policy
    kfac = KFACOptimizer(kfac_policy, lr=0.03, inv_update_freq=args.inv_update_freq)

    clock = PhaseClock()

    def adam_update() -> None:
        clock.start()
        distribution, values = policy_forward(adam_policy, batch["obs"])
        clock.tick("forward pass")
        loss = ppo_loss(distribution, values, batch["actions"], batch["old_log_prob"], batch["advantages"], batch["returns"])
        adam_policy.optimizer.zero_grad()
        clock.tick("training loss + zero_grad")
        loss.backward()
        clock.tick("training loss backward")
        torch.nn.utils.clip_grad_norm_(adam_policy.parameters(), 0.5)
        adam_policy.optimizer.step()
        clock.tick("step (Adam: clip + Adam.step)")

    def kfac_update() -> None:
        clock.start()
        with kfac.record_curvature() as curvature:
            distribution, values = policy_forward(kfac_policy, batch["obs"], curvature)
            clock.tick("forward pass")
            fisher_loss = sampled_fisher_losses(distribution, values, vf_fisher_coef=1.0).mean()
            clock.tick("Fisher loss")
            curvature.backward(fisher_loss, retain_graph=True)
            clock.tick("Fisher backward + G")
        clock.tick("merging the statistics")
        loss = ppo_loss(distribution, values, batch["actions"], batch["old_log_prob"], batch["advantages"], batch["returns"])
        kfac.zero_grad()
        clock.tick("training loss + zero_grad")
        loss.backward()
        clock.tick("training loss backward")
        kfac.step()
        clock.tick("step (Adam: clip + Adam.step)")

    fastest_phases: dict[str, dict[str, float]] = {"adam": {}, "kfac": {}}

    def per_update_ms(update, name: str) -> float:
        clock.reset()
        start = time.perf_counter()
        for _ in range(args.updates):
            update()
        elapsed = (time.perf_counter() - start) / args.updates * 1e3
        for phase, total in clock.totals.items():
            ms = total / args.updates * 1e3
            fastest_phases[name][phase] = min(ms, fastest_phases[name].get(phase, math.inf))
        return elapsed

    for update, name in ((adam_update, "adam"), (kfac_update, "kfac")):  # warm-up
        per_update_ms(update, name)
    fastest_phases = {"adam": {}, "kfac": {}}
    adam_ms, kfac_ms = [], []
    for round_ in range(args.rounds):  # alternate which goes first, so that neither always runs on a warm cache
        if round_ % 2:
            kfac_ms.append(per_update_ms(kfac_update, "kfac"))
            adam_ms.append(per_update_ms(adam_update, "adam"))
        else:
            adam_ms.append(per_update_ms(adam_update, "adam"))
            kfac_ms.append(per_update_ms(kfac_update, "kfac"))
    ratios = [k / a for k, a in zip(kfac_ms, adam_ms)]

    hidden = str(tuple(net_arch))
    n_params = sum(p.numel() for p in kfac_policy.parameters())
    print(
        f"batch {args.batch}, MlpPolicy {env_id} {hidden}, {n_params} parameters, inv_update_freq {args.inv_update_freq}",
        end=", ",
    )
    print(f"{args.rounds} rounds x {args.updates} updates")
    print(f"Adam update  : median {statistics.median(adam_ms):7.2f} ms")
    print(f"K-FAC update : median {statistics.median(kfac_ms):7.2f} ms  (eigendecompositions amortized)")
    print(
        f"ratio K-FAC/Adam: median {statistics.median(ratios):.2f} over rounds (min {min(ratios):.2f}, max {max(ratios):.2f});"
    )
    print(f"                  fastest round of each: {min(kfac_ms) / min(adam_ms):.2f}")
    print("per phase, ms per update, fastest round (K-FAC | Adam):")
    for phase in fastest_phases["kfac"]:
        adam = fastest_phases["adam"].get(phase)
        print(f"  {phase:32s} {fastest_phases['kfac'][phase]:6.2f} | " + ("     -" if adam is None else f"{adam:6.2f}"))
    # what each update computes, apart from how fast: a refresh step first, so that the counted one is not one
    kfac_update()
    adam_flops, kfac_flops = matmul_flops(adam_update), matmul_flops(kfac_update)
    print(
        f"matrix-product FLOPs per update (torch's FlopCounterMode; eigendecompositions not counted): Adam "
        f"{adam_flops / 1e6:.1f} M, K-FAC {kfac_flops / 1e6:.1f} M, ratio {kfac_flops / adam_flops:.2f}"
    )
    assert kfac.skipped_steps == 0, "the benchmark must time real steps"


def matmul_flops(update: Callable[[], None]) -> int:
    """The FLOPs of the matrix products (and convolutions) of one call of ``update``, as torch counts them."""
    with FlopCounterMode(display=False) as counter:
        update()
    return counter.get_total_flops()


if __name__ == "__main__":
    main()
