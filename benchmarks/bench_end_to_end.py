"""End to end: environment steps per second of PPOKFAC against PPOSGD over a whole run, and the memory of each
optimizer's state against the model's.

Both algorithms train on the same environment in this process on one torch thread, in alternating chunks of
``--chunk`` steps (default 10240, five 2048-step iterations), so that drifts of the machine hit both; a chunk's
wall time includes rollouts, ``train()`` and SB3's bookkeeping, everything a user waits for. The state memory is
counted from the tensors: K-FAC's factors, their eigendecompositions and momentum buffers (the actor's and the
critic's optimizer), Adam's two moments, against the parameters of the policy (actor and critic).

    python benchmarks/bench_end_to_end.py [--env Hopper-v5] [--timesteps 100000] [--chunk 10240]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Iterable

import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import PPOKFAC, PPOSGD, KFACOptimizer


def tensor_bytes(tensors: Iterable[object]) -> int:
    return sum(t.numel() * t.element_size() for t in tensors if isinstance(t, torch.Tensor))


def optimizer_bytes(optimizer: torch.optim.Optimizer | None) -> int:
    """The bytes of an optimizer's state: per-parameter state (momentum, Adam's moments) and K-FAC's factors."""
    if optimizer is None:
        return 0
    total = sum(tensor_bytes(state.values()) for state in optimizer.state.values())
    if isinstance(optimizer, KFACOptimizer):
        for pair in optimizer.factors.values():
            total += sum(tensor_bytes((f.value, f.eigvecs, f.eigvals)) for f in pair)
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--chunk", type=int, default=10_240, help="steps per alternating chunk")
    parser.add_argument("--net-arch", type=int, nargs="+", default=None, help="hidden sizes of actor and critic")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    kwargs = {} if args.net_arch is None else {"policy_kwargs": dict(net_arch=dict(pi=args.net_arch, vf=args.net_arch))}
    models = {
        name: cls("MlpPolicy", VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed)), seed=args.seed, **kwargs)
        for name, cls in (("PPOKFAC", PPOKFAC), ("PPOSGD", PPOSGD))
    }
    seconds = dict.fromkeys(models, 0.0)
    done = 0
    while done < args.timesteps:
        steps = min(args.chunk, args.timesteps - done)
        for name, model in models.items():
            start = time.perf_counter()
            model.learn(steps, reset_num_timesteps=done == 0)
            seconds[name] += time.perf_counter() - start
        done += steps
    print(f"machine: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores; ", end="")
    print(f"torch {torch.__version__}, one thread; {args.env}, {args.timesteps} steps each, chunks of {args.chunk}")
    print("| algorithm | steps | wall s | steps/s | / PPOSGD | optimizer state (B) | parameters (B) | state / parameters |")
    print("|---|---|---|---|---|---|---|---|")
    rate = {name: models[name].num_timesteps / seconds[name] for name in models}
    for name, model in models.items():
        params = tensor_bytes(model.policy.parameters())
        state = optimizer_bytes(model.policy.optimizer) + optimizer_bytes(getattr(model, "critic_optimizer", None))
        cells = [name, str(model.num_timesteps), f"{seconds[name]:.1f}", f"{rate[name]:.0f}"]
        cells += [f"{rate[name] / rate['PPOSGD']:.2f}", str(state), str(params), f"{state / params:.2f}"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
