"""The seeds behind the thresholds of tests/test_learning.py: each of its cases on seeds 0, 1, 2.

A test runs seed 0 and asserts a threshold set below the lowest of these seeds' returns; this script prints the
returns that its docstrings quote, so that a threshold can be re-measured when a default changes::

    python benchmarks/learning_tests.py --algo ppokfac                              # every case
    python benchmarks/learning_tests.py --algo acktr --cases cartpole,identity_box
    python benchmarks/learning_tests.py --algo ppokfac --kwargs '{"adaptive_lr_kwargs": {"delta": 0.02}}'

The measure is the test's: the mean training return of the last 100 episodes, or for the identity tasks the
deterministic policy's mean return over 20 evaluation episodes.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD

ALGOS: dict[str, type[OnPolicyAlgorithm]] = {"ppokfac": PPOKFAC, "acktr": ACKTR, "pposgd": PPOSGD}
SEEDS = (0, 1, 2)
# a case: (algorithm, seed, keyword arguments) -> the return the test measures
Case = Callable[[type[OnPolicyAlgorithm], int, dict[str, Any]], float]


def _training_return(model: OnPolicyAlgorithm) -> float:
    return float(np.mean([episode["r"] for episode in model.ep_info_buffer or ()]))


def threshold_case(env_id: str, budget: int | None = None) -> Case:
    """test_reaches_the_return_threshold: 8 environments × 128 steps per update, 40960 steps (PPOSGD 20480).

    :param env_id: the environment
    :param budget: steps in place of the test's
    """

    def run(algo: type[OnPolicyAlgorithm], seed: int, kwargs: dict[str, Any]) -> float:
        env = make_vec_env(env_id, n_envs=8, seed=seed)
        steps = budget or (20480 if algo is PPOSGD else 40960)
        return _training_return(algo("MlpPolicy", env, n_steps=128, seed=seed, **kwargs).learn(steps))

    return run


def identity_case(task: str, budget: int | None = None) -> Case:
    """test_solves_sb3_s_identity_tasks_at_short_settings: SB3's identity tasks, 3000 steps (3500 for ACKTR on box).

    :param task: "discrete" or "box"
    :param budget: steps in place of the test's
    """

    def run(algo: type[OnPolicyAlgorithm], seed: int, kwargs: dict[str, Any]) -> float:
        env = DummyVecEnv([lambda: Monitor(IdentityEnv(4) if task == "discrete" else IdentityEnvBox(eps=0.5))])
        gamma, policy_kwargs = (0.4, {}) if task == "discrete" else (0.95, dict(net_arch=[64, 64]))
        settings = {} if task == "discrete" else dict(n_steps=256)
        steps = budget or (3500 if (task, algo) == ("box", ACKTR) else 3000)
        model = algo("MlpPolicy", env, gamma=gamma, seed=seed, policy_kwargs=policy_kwargs, **{**settings, **kwargs})
        episodes, _ = evaluate_policy(model.learn(steps), env, n_eval_episodes=20, return_episode_rewards=True)
        return float(np.mean(episodes))

    return run


def cartpole_short(algo: type[OnPolicyAlgorithm], seed: int, kwargs: dict[str, Any]) -> float:
    """test_learns_cartpole_at_short_settings: 256 steps per update, 10k steps."""
    return _training_return(algo("MlpPolicy", "CartPole-v1", n_steps=256, seed=seed, **kwargs).learn(10_000))


def pendulum(algo: type[OnPolicyAlgorithm], seed: int, kwargs: dict[str, Any]) -> float:
    """test_learns_pendulum_at_short_settings: 4 environments × 512 steps per update, γ 0.9, VecNormalize, 100k."""
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=4, seed=seed))
    return _training_return(algo("MlpPolicy", env, n_steps=512, gamma=0.9, seed=seed, **kwargs).learn(100_000))


CASES: dict[str, Case] = {
    "cartpole": threshold_case("CartPole-v1"),
    "inverted_pendulum": threshold_case("InvertedPendulum-v5"),
    "identity_discrete": identity_case("discrete"),
    "identity_box": identity_case("box"),
    "cartpole_short": cartpole_short,
    "pendulum": pendulum,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), required=True)
    parser.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of: {', '.join(CASES)}")
    parser.add_argument("--kwargs", default="{}", help="JSON: keyword arguments for the algorithm, over the case's own")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1, as tests/conftest.py sets them)")
    args = parser.parse_args()
    cases = args.cases.split(",")
    unknown = [case for case in cases if case not in CASES]
    if unknown:
        parser.error(f"--cases: unknown {unknown}; allowed: {', '.join(CASES)}")
    torch.set_num_threads(args.threads)
    gym.logger.min_level = 40
    kwargs = json.loads(args.kwargs)
    for case in cases:
        returns = [CASES[case](ALGOS[args.algo], seed, kwargs) for seed in SEEDS]
        print(f"{case} {args.algo} {json.dumps(kwargs)}: " + ", ".join(f"{r:.1f}" for r in returns), flush=True)


if __name__ == "__main__":
    main()
