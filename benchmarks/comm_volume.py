"""Values that data-parallel K-FAC exchanges per recording, step and refresh, for SB3's MlpPolicy (docs/distributed.md).

Counted from the blocks of PPOKFAC's optimizers with the critic fitted by its own K-FAC (``critic_fit="kfac"``: the
actor's optimizer, and the critic's; the default Adam critic exchanges its gradients alone, the critic row's middle
column, on each of its steps): the
statistics' all-reduce carries every block's A and G (or G's diagonal), the gradients' all-reduce every
parameter and a flag for it, the eigendecompositions' broadcasts d + d² values per dense factor that is
decomposed. The row counts, and a check, travel apart as a few int64 values.

    python benchmarks/comm_volume.py
"""

from __future__ import annotations

import warnings

from sb3_kfac import PPOKFAC
from sb3_kfac.kfac import KFACOptimizer

POLICIES = {"Hopper-v5": {}, "Humanoid-v5": dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))}


def volume(optimizer: KFACOptimizer) -> tuple[int, int, int]:
    """(statistics, gradients, eigendecompositions) in values."""
    statistics = eigen = 0
    free = {h.name for h in optimizer.registration.free_helpers}
    for name, (a, g) in optimizer.factors.items():
        statistics += (a.dim**2 if not a.diagonal else 0) + (g.dim if g.diagonal else g.dim**2)
        if name in free and optimizer.free_curvature == "damping":
            continue  # stepped by its gradient over the damping: never decomposed
        eigen += sum(f.dim + f.dim**2 for f in (a, g) if not f.diagonal)
    params = [p for group in optimizer.param_groups for p in group["params"]]
    gradients = sum(p.numel() + 1 for p in params) + 1
    return statistics, gradients, eigen


def main() -> None:
    warnings.filterwarnings("ignore")
    print("| policy | optimizer | statistics per recording | gradients per step | eigendecompositions per refresh |")
    print("|---|---|---|---|---|")
    for env, policy_kwargs in POLICIES.items():
        model = PPOKFAC("MlpPolicy", env, n_steps=64, policy_kwargs=policy_kwargs, critic_fit="kfac")
        for label, optimizer in (("actor", model.policy.optimizer), ("critic", model.critic_optimizer)):
            assert isinstance(optimizer, KFACOptimizer)
            cells = [f"{n:,} ({4 * n / 1e6:.3f} MB)".replace(",", " ") for n in volume(optimizer)]
            print(f"| {env} | {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
