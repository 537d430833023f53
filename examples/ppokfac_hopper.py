"""Train PPOKFAC (or ACKTR, PPOSGD) on Hopper-v5 at the package's defaults, as a plain SB3 script.

The defaults are the report's settings with the ablation's changes (``report_settings()`` gives the report's own).

The only line that differs from an SB3 PPO script is the import: ``from sb3_kfac import PPOKFAC``.

    python examples/ppokfac_hopper.py --timesteps 50000 --tensorboard-log runs/
    tensorboard --logdir runs/
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD

ALGOS = {"ppokfac": PPOKFAC, "acktr": ACKTR, "pposgd": PPOSGD}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="ppokfac")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--timesteps", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tensorboard-log", default=None)
    parser.add_argument("--save-path", default=None, help="default: <algo>_<env>")
    parser.add_argument("--progress-bar", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)  # the report's optimization times are on one CPU
    save_path = args.save_path or f"{args.algo}_{args.env}"

    env = VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed))  # normalized observations and rewards
    model = ALGOS[args.algo]("MlpPolicy", env, seed=args.seed, verbose=1, tensorboard_log=args.tensorboard_log)
    model.learn(total_timesteps=args.timesteps, progress_bar=args.progress_bar)
    model.save(save_path)
    env.save(f"{save_path}_vecnormalize.pkl")

    returns = [episode["r"] for episode in model.ep_info_buffer]
    print(
        f"{args.algo} trained {args.timesteps} steps on {args.env}: mean return of the last {len(returns)} training "
        f"episodes {np.mean(returns):.1f}; saved {save_path}.zip and {save_path}_vecnormalize.pkl"
    )


if __name__ == "__main__":
    main()
