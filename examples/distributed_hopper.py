"""Train PPOKFAC (or ACKTR, PPOSGD) on Hopper-v5 on several processes at once, with torch.distributed.

Every process (rank) runs its own environment and collects its own samples; every update uses the samples of
all ranks, and the ranks stay identical. The SB3 script gains one argument, ``distributed=True``, and saves on
rank 0 only:

    torchrun --standalone --nproc_per_node=2 examples/distributed_hopper.py --timesteps 100000
"""

from __future__ import annotations

import argparse

import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD

ALGOS = {"ppokfac": PPOKFAC, "acktr": ACKTR, "pposgd": PPOSGD}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="ppokfac")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--timesteps", type=int, default=1_000_000, help="steps of each rank")
    parser.add_argument("--seed", type=int, default=0, help="rank r's environments and samples use seed + r")
    parser.add_argument("--save-path", default=None, help="default: <algo>_<env>_distributed")
    args = parser.parse_args()
    torch.set_num_threads(1)
    save_path = args.save_path or f"{args.algo}_{args.env}_distributed"

    env = VecNormalize(make_vec_env(args.env, n_envs=1))  # its statistics are merged over the ranks
    # distributed=True: the process group from torchrun's environment, gloo on CPU (NCCL with CUDA)
    model = ALGOS[args.algo]("MlpPolicy", env, seed=args.seed, verbose=1, distributed=True)
    model.learn(total_timesteps=args.timesteps)  # rank 0 logs
    if model.distributed.is_main:  # the ranks hold the same model: one saves it
        model.save(save_path)
        env.save(f"{save_path}_vecnormalize.pkl")
        ranks = model.distributed.world_size
        print(f"{args.algo} trained {model.num_timesteps} steps on each of {ranks} ranks; saved {save_path}")
    torch.distributed.barrier()  # no rank tears gloo down while another still talks to it
    torch.distributed.destroy_process_group()


if __name__ == "__main__":
    main()
