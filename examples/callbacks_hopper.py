"""PPOKFAC with SB3's callbacks: periodic evaluation (EvalCallback) and checkpoints (CheckpointCallback).

Everything here is plain SB3; PPOKFAC adds its KL-adaptive learning rate to the callbacks by itself, and a
small callback below prints η as it adapts.

    python examples/callbacks_hopper.py --timesteps 100000 --log-dir runs/callbacks
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import PPOKFAC


class PrintLearningRate(BaseCallback):
    """Print the adapted learning rate at the start of each rollout (after the previous update adapted it)."""

    def _on_rollout_start(self) -> None:
        print(f"step {self.num_timesteps}: learning rate {self.model.policy.optimizer.param_groups[0]['lr']:.4g}")

    def _on_step(self) -> bool:
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--timesteps", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-freq", type=int, default=10_000)
    parser.add_argument("--save-freq", type=int, default=50_000)
    parser.add_argument("--log-dir", type=Path, default=Path("runs/callbacks"))
    args = parser.parse_args()
    torch.set_num_threads(1)

    env = VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed))
    # evaluation: the training env's observation statistics (EvalCallback copies them), raw rewards
    eval_env = VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed + 1000), training=False, norm_reward=False)
    callbacks = [
        EvalCallback(
            eval_env,
            eval_freq=args.eval_freq,
            n_eval_episodes=5,
            best_model_save_path=str(args.log_dir / "best"),
            log_path=str(args.log_dir / "eval"),
        ),
        CheckpointCallback(args.save_freq, str(args.log_dir / "checkpoints"), name_prefix="ppokfac", save_vecnormalize=True),
        PrintLearningRate(),
    ]
    model = PPOKFAC("MlpPolicy", env, seed=args.seed, verbose=0, tensorboard_log=str(args.log_dir / "tb"))
    model.learn(total_timesteps=args.timesteps, callback=callbacks)
    model.save(args.log_dir / "ppokfac_final")
    env.save(str(args.log_dir / "ppokfac_final_vecnormalize.pkl"))
    print(f"best mean evaluation return {callbacks[0].best_mean_reward:.1f}; models and logs under {args.log_dir}")


if __name__ == "__main__":
    main()
