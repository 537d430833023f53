"""Train a PPO-style agent on Hopper-v5 with KFACOptimizer, on SB3's own rollout machinery.

This is the README's main job until the PPOKFAC algorithm lands: SB3's ``PPO`` with its ``train()`` replaced
by the report's update (whole batch per K-FAC step, 2 epochs, true-Fisher curvature, the KL-adaptive step
size η ÷ 1.5 above 2δ and × 1.5 below δ/2). Everything else — rollouts, GAE, VecNormalize, logging,
``save`` — is SB3's.

    python examples/kfac_ppo_hopper.py --timesteps 20000 --tensorboard-log runs/
"""

from __future__ import annotations

import argparse
import copy

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import kl_divergence
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import KFACOptimizer
from sb3_kfac.common.fisher import policy_forward, sampled_fisher_losses


class KFACPPOExample(PPO):
    """PPO's clipped objective optimized by K-FAC with the report's KL-adaptive learning rate."""

    def __init__(self, *args, kfac_lr: float = 0.03, target_kl_delta: float = 0.002, vf_fisher_coef: float = 1.0, **kwargs):
        self.kfac_lr = kfac_lr
        self.target_kl_delta = target_kl_delta
        self.vf_fisher_coef = vf_fisher_coef
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        # K-FAC needs the modules, not just the parameters, so it replaces the optimizer SB3 built
        self.policy.optimizer = KFACOptimizer(
            self.policy, lr=self.kfac_lr, momentum=0.9, damping=1e-2, kl_clip=1e-2, weight_decay=3e-4, inv_update_freq=2
        )

    def train(self) -> None:
        self.policy.set_training_mode(True)
        optimizer: KFACOptimizer = self.policy.optimizer  # type: ignore[assignment]
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        data = next(self.rollout_buffer.get(batch_size=None))  # the whole batch: one K-FAC step per epoch
        advantages = (data.advantages - data.advantages.mean()) / (data.advantages.std() + 1e-8)
        with torch.no_grad():
            # SB3 policies reuse one Distribution object: keep a shallow copy holding the old parameters
            old_distribution = copy.copy(self.policy.get_distribution(data.observations))

        for _ in range(self.n_epochs):
            with optimizer.record_curvature() as curvature:
                distribution, values = policy_forward(self.policy, data.observations, curvature)
                fisher_loss = sampled_fisher_losses(distribution, values, self.vf_fisher_coef).mean()
                curvature.backward(fisher_loss, retain_graph=True)
            ratio = torch.exp(distribution.log_prob(data.actions) - data.old_log_prob)
            policy_loss = -torch.min(advantages * ratio, advantages * ratio.clamp(1 - clip_range, 1 + clip_range)).mean()
            value_loss = (data.returns - values).pow(2).mean()
            loss = policy_loss + self.vf_coef * value_loss - self.ent_coef * distribution.entropy().mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()

        with torch.no_grad():
            kl = kl_divergence(old_distribution, self.policy.get_distribution(data.observations)).mean().item()
        lr = optimizer.param_groups[0]["lr"]
        if kl >= 2 * self.target_kl_delta:
            lr /= 1.5
        elif kl <= self.target_kl_delta / 2:
            lr *= 1.5
        optimizer.param_groups[0]["lr"] = min(max(lr, 1e-8), 1.0)
        self._n_updates += self.n_epochs
        self.logger.record("train/learning_rate", optimizer.param_groups[0]["lr"])
        self.logger.record("train/kl", kl)
        self.logger.record("train/trust_scale", optimizer.last_trust_scale)
        self.logger.record("train/policy_loss", policy_loss.item())
        self.logger.record("train/value_loss", value_loss.item())
        self.logger.record("train/skipped_steps", optimizer.skipped_steps)
        self.logger.record("train/n_updates", self._n_updates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tensorboard-log", default=None)
    parser.add_argument("--save-path", default="kfac_ppo_hopper")
    args = parser.parse_args()
    torch.set_num_threads(1)

    env = VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed))
    model = KFACPPOExample(
        "MlpPolicy", env, n_steps=2048, n_epochs=2, seed=args.seed, verbose=1, tensorboard_log=args.tensorboard_log
    )
    model.learn(total_timesteps=args.timesteps, tb_log_name="KFACPPOExample")
    model.save(args.save_path)
    env.save(f"{args.save_path}_vecnormalize.pkl")
    episodes = [info["r"] for info in model.ep_info_buffer]
    print(
        f"trained {args.timesteps} steps on {args.env}: mean return of the last {len(episodes)} episodes "
        f"{sum(episodes) / max(len(episodes), 1):.1f}, saved to {args.save_path}.zip"
    )


if __name__ == "__main__":
    main()
