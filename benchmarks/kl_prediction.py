"""How well ACKTR's trust region predicts the KL of the update it takes, over its first updates.

ACKTR takes one K-FAC step per update, so its step's predicted KL, ½η²ν²Σ⟨V, ∇⟩ (``KFACOptimizer.last_predicted_kl``,
what ``kl_clip`` bounds), can be set beside the update's measured KL(π_old ‖ π_new) on its batch. Between the two
stand momentum (the buffer adds earlier directions the clip did not see), the block-diagonal Kronecker model of the
Fisher, and the step's length (the KL is quadratic only near zero). A third column separates them: the exact
Fisher's quadratic form of the change in the parameters the update made, ½ΔθᵀFΔθ on the same batch, from the
Jacobian-vector product of the policy's Gaussian along Δθ (the linearized KL; a diagonal Gaussian's Fisher is closed-form).
Box actions with ``MlpPolicy``'s diagonal Gaussian only::

    python benchmarks/kl_prediction.py --env InvertedDoublePendulum-v5 --updates 10 --setting 'defaults={}' \\
        --setting 'without momentum={"kfac_kwargs": {"momentum": 0.0}}' \\
        --setting 'dampening 0.9={"kfac_kwargs": {"dampening": 0.9}}' \\
        --setting 'log_std by its exact block={"kfac_kwargs": {"free_curvature": "exact"}}' \\
        --out benchmarks/results/trust_region/acktr_first_updates.md
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import ACKTR
from sb3_kfac.common.critic import action_distribution_kept


class _Probed(ACKTR):
    """ACKTR that keeps, for each update, the KLs that set its step beside the one it measured."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.rows: list[dict[str, float]] = []
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        before = [p.detach().clone() for p in self.policy.parameters()]
        super().train()
        after = [p.detach().clone() for p in self.policy.parameters()]
        obs = self.rollout_buffer.to_torch(self.rollout_buffer.observations.reshape(-1, *self.observation_space.shape))
        lin = _linearized_kl(self, obs, before, after)
        self.rows.append(
            {
                "measured": math.nan if self.kl_after_update is None else float(self.kl_after_update),
                "predicted": float(self.policy.optimizer.last_predicted_kl),
                "linearized": lin,
                "trust_scale": float(self.policy.optimizer.last_trust_scale),
                "learning_rate": float(self.policy.optimizer.param_groups[0]["lr"]),
                "std": float(self.policy.log_std.detach().exp().mean()),
            }
        )


class _Gaussian(torch.nn.Module):
    """The policy's diagonal Gaussian on a batch, as (mean, log std): a module, so that ``functional_call`` can set its
    parameters."""

    def __init__(self, policy: torch.nn.Module) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        distribution = self.policy.get_distribution(obs).distribution
        return distribution.mean, distribution.scale.log()


def _linearized_kl(model: ACKTR, obs: torch.Tensor, before: list[torch.Tensor], after: list[torch.Tensor]) -> float:
    """½ΔθᵀFΔθ of the diagonal Gaussian on ``obs`` at ``before``, Δθ = after − before, by one forward-mode pass; the
    policy's parameters and its action distribution are left as they were.

    :param model: the ACKTR model whose ``MlpPolicy`` (a diagonal Gaussian) is read
    :param obs: the batch of (normalized) observations
    :param before: the policy's parameters before the update, in ``parameters()`` order
    :param after: and after it
    """
    gaussian = _Gaussian(model.policy)
    names = [f"policy.{name}" for name, _ in model.policy.named_parameters()]
    primals = dict(zip(names, before))
    tangents = {name: a - b for name, a, b in zip(names, after, before)}
    with action_distribution_kept(model.policy):
        (_, log_std), (d_mean, d_log_std) = torch.func.jvp(
            lambda params: torch.func.functional_call(gaussian, params, (obs,)), (primals,), (tangents,)
        )
    # KL(N(μ, σ) ‖ N(μ + dμ, σ e^{dℓ})) ≈ ½ Σ (dμ² / σ² + 2 dℓ²) per sample, to second order
    return float(0.5 * ((d_mean / log_std.exp()) ** 2 + 2 * d_log_std**2).sum(dim=1).mean())


def first_updates(env_id: str, kwargs: dict[str, Any], seed: int, updates: int) -> list[dict[str, float]]:
    """The first updates of ACKTR on an environment, observations and rewards normalized as the packaged YAML does.

    :param env_id: the environment
    :param kwargs: ACKTR's keyword arguments
    :param seed: the run's seed
    :param updates: how many updates
    """
    torch.set_num_threads(1)
    env = VecNormalize(make_vec_env(env_id, n_envs=1, seed=seed))
    model = _Probed("MlpPolicy", env, seed=seed, **kwargs)
    model.learn(updates * model.n_steps * model.n_envs)
    return model.rows


def table(rows: list[dict[str, float]]) -> list[str]:
    """One setting's updates as a Markdown table.

    :param rows: its updates, as ``first_updates`` returns them
    """
    lines = [
        "| update | η | ν | predicted KL | linearized KL | measured KL | measured / predicted | std after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows, 1):
        ratio = r["measured"] / r["predicted"] if r["predicted"] > 0 else float("nan")
        cells = [f"{r['learning_rate']:.4g}", f"{r['trust_scale']:.2f}", f"{r['predicted']:.2e}"]
        cells += [f"{r['linearized']:.2e}", f"{r['measured']:.2e}", f"{ratio:.3g}", f"{r['std']:.2f}"]
        lines.append(f"| {i} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="InvertedDoublePendulum-v5")
    parser.add_argument("--updates", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--setting", action="append", required=True, help="name=JSON of ACKTR keyword arguments")
    parser.add_argument("--out", type=Path, help="write the tables there as Markdown (else print them)")
    args = parser.parse_args()
    command = "python benchmarks/kl_prediction.py " + " ".join(
        [f"--env {args.env}", f"--updates {args.updates}", f"--seed {args.seed}"]
        + [f"--setting '{s}'" for s in args.setting]
        + ([f"--out {args.out}"] if args.out else [])
    )
    lines = [
        f"# ACKTR's first {args.updates} updates on {args.env}, seed {args.seed}: predicted, linearized and measured KL",
        "",
        f"<!-- generated by `{command}`; do not edit by hand -->",
        "",
        "Predicted: ½η²ν²Σ⟨V, ∇⟩ of the update's new direction νV, what `kl_clip` bounds (with `dampening` d it enters",
        "the step as (1 − d)νV). Linearized: ½ΔθᵀFΔθ of the exact Fisher on the update's batch for the change Δθ the",
        "update made (momentum included). Measured: KL(π_old ‖ π_new) on the batch (`train/kl`). See the script's",
        "docstring.",
        "",
    ]
    for setting in args.setting:
        name, _, spec = setting.partition("=")
        lines += [f"## {name}: `{spec}`", "", *table(first_updates(args.env, json.loads(spec), args.seed, args.updates)), ""]
    text = "\n".join(lines)
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
