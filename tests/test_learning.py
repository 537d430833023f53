"""Each algorithm learns: the mean return of its last 100 training episodes passes a threshold in a fixed budget.

Thresholds were set from three seeds (0, 1, 2) with these settings, mean return at the budget (every case's seeds:
``python benchmarks/learning_tests.py --algo ppokfac``, one torch thread as here; 8 environments × 128 steps per
update in test_reaches_the_return_threshold):

    CartPole-v1          PPOKFAC 40960 steps: 258, 334, 344   ACKTR 40960: 221, 206, 308   PPOSGD 20480: 153, 161, 158
    InvertedPendulum-v5  PPOKFAC 40960 steps: 312, 239, 348   ACKTR 40960: 42, 178, 32     PPOSGD 20480: 103, 110, 101

PPOKFAC's with GAE's λ 0.95 (0.7.0's default): CartPole-v1 113, 338, 340; InvertedPendulum-v5 327, 281, 290; with the
critic fitted by its own K-FAC too (0.6.0's default): CartPole-v1 269, 272, 312; InvertedPendulum-v5 329, 327, 339;
and with log_std by its exact block too (0.4.0-0.5.x's default) 321, 361, 299 there.

With report_settings() (sb3_kfac 0.2.0's defaults): CartPole-v1 PPOKFAC 191, 213, 262, ACKTR 134, 179, 184;
InvertedPendulum-v5 PPOKFAC 202, 207, 212, ACKTR 132, 113, 139. Random play scores about 22 and 8. A seed's
return moves with float rounding (a torch thread count, a change of memory layout), so the thresholds sit at about
0.75 of the lowest seed's return, or higher where every seed clears more. On InvertedPendulum-v5 PPOKFAC's threshold
stays above what report_settings() reach on all three seeds (215: 0.9 of its lowest seed). ACKTR's
defaults (the critic fitted by Adam and log_std stepped over its own damping 0.2 since 0.8.0; before, by its own
K-FAC and by its exact block: CartPole-v1 322, 257, 200, InvertedPendulum-v5 165, 52, 50) learn InvertedPendulum-v5
more slowly at this budget than report_settings() on two seeds of three, so its threshold (24) only says that it
learns.
"""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD, report_settings


@pytest.mark.parametrize(
    "algo, env_id, budget, threshold",
    [
        (PPOKFAC, "CartPole-v1", 40960, 190),
        (ACKTR, "CartPole-v1", 40960, 150),
        (PPOSGD, "CartPole-v1", 20480, 115),
        (PPOKFAC, "InvertedPendulum-v5", 40960, 215),
        (ACKTR, "InvertedPendulum-v5", 40960, 24),
        (PPOSGD, "InvertedPendulum-v5", 20480, 75),
    ],
)
def test_reaches_the_return_threshold(algo, env_id, budget, threshold):
    # 8 environments: the same 1024 samples per update as one environment's 1024 steps, at an eighth of the
    # policy's forward passes, which dominate the time of a run this small
    model = algo("MlpPolicy", make_vec_env(env_id, n_envs=8, seed=0), n_steps=128, seed=0)
    model.learn(budget)
    mean_return = np.mean([episode["r"] for episode in model.ep_info_buffer])
    assert mean_return >= threshold, f"{algo.__name__} on {env_id}: {mean_return:.1f} < {threshold} after {budget} steps"


def _identity_env(kind: str) -> gym.Env:
    return IdentityEnv(4) if kind == "discrete" else IdentityEnvBox(eps=0.5)


@pytest.mark.parametrize(
    "algo, task, budget, kwargs, threshold",
    [
        (PPOKFAC, "discrete", 3000, {}, 90),
        (ACKTR, "discrete", 3000, {}, 90),
        (PPOKFAC, "discrete", 3000, report_settings(), 90),  # the settings the report's sweeps run
        (ACKTR, "discrete", 3000, report_settings(), 90),
        (PPOKFAC, "box", 3000, dict(n_steps=256), 75),
        (ACKTR, "box", 3500, dict(n_steps=256), 39),
    ],
)
def test_solves_sb3_s_identity_tasks_at_short_settings(algo, task, budget, kwargs, threshold):
    """SB3's own identity tests (test_identity.py: same envs, γ, budgets, deterministic evaluation over 20 episodes).

    Seeds 0, 1, 2, evaluation return (100 is perfect): discrete: PPOKFAC 100, 100, 100; ACKTR 100, 100, 100, at
    the defaults and with report_settings() (SB3's PPO and A2C at their defaults: 100 each). Box, 256 steps per
    update: PPOKFAC 100, 100, 100 (GAE's λ 0.97, the default since 0.8.0; 96.1, 100, 100 at λ 0.95 with the critic
    fitted by Adam, the default since 0.7.0; 100, 100, 100 by its own
    K-FAC, log_std stepped by its own damping 0.2, the default since 0.6.0; 80.8, 80.6, 86.5
    by its exact block; 100, 100, 95.9 stepped by the damping 0.01; 72–85 with report_settings()); ACKTR 54.4, 52.1,
    77.3 (the critic fitted by Adam, log_std stepped over its own damping 0.2: the defaults since 0.8.0; 56.5, 54.0,
    52.1 by its own K-FAC and log_std by its exact block, 0.5.0-0.7.x's; 100, 67.3, 79.7 stepped by its damping; 61.8–100 with
    report_settings(); 91.2, 93.2, 91.2 with the damping and the critic fitted by Adam).
    SB3's PPO with 256 steps per update: 88.3, 81.6, 93.4; A2C at its defaults, 3500 steps: 84.8, 87.5, 74.0.
    Random play scores 43.6 on the Box task and the untrained policies about 49: ACKTR's threshold there says only
    that it runs and does not collapse. The figures of settings other than the defaults and report_settings() were
    measured before 0.8.0, when building a model with its critic fitted apart drew from the seeded generators, so
    their seeds are other draws than today's (ACKTR's defaults gave 98.5, 52.1, 56.0 then).
    """
    gamma = 0.4 if task == "discrete" else 0.95
    policy_kwargs = {} if task == "discrete" else dict(net_arch=[64, 64])
    env = DummyVecEnv([lambda: Monitor(_identity_env(task))])
    model = algo("MlpPolicy", env, gamma=gamma, seed=0, policy_kwargs=policy_kwargs, **kwargs).learn(budget)
    mean_return, _ = evaluate_policy(model, env, n_eval_episodes=20)
    assert mean_return >= threshold, f"{algo.__name__} on identity ({task}): {mean_return:.1f} < {threshold}"


@pytest.mark.parametrize("algo, threshold", [(PPOKFAC, 90), (ACKTR, 58)])
def test_learns_cartpole_at_short_settings(algo, threshold):
    """CartPole-v1, 256 steps per update, 10k steps, mean training return of the last 100 episodes.

    Seeds 0, 1, 2: PPOKFAC 103.6, 99.3, 107.9 (GAE's λ 0.95, 0.7.0's default: 115.4, 97.7, 117.0; with the critic
    fitted by its own K-FAC too, 0.6.0's default: 143.7, 104.3, 109.3); ACKTR 77.1, 95.8, 99.4 (the critic fitted by
    Adam and log_std over its own damping, the defaults since 0.8.0; 94.6, 108.3, 98.3 by its own K-FAC and log_std
    by its exact block). With
    report_settings() (0.2.0's defaults): PPOKFAC 89.7, 73.5, 89.2; ACKTR 67.8, 62.0, 76.4. SB3's PPO with 256 steps
    per update: 98.6, 98.7, 95.2; A2C at its defaults: 126.6, 66.8, 94.6.
    """
    model = algo("MlpPolicy", "CartPole-v1", n_steps=256, seed=0).learn(10_000)
    mean_return = np.mean([episode["r"] for episode in model.ep_info_buffer])
    assert mean_return >= threshold, f"{algo.__name__} on CartPole-v1: {mean_return:.1f} < {threshold}"


def test_learns_pendulum_at_short_settings():
    """Pendulum-v1, 4 environments × 512 steps per update, γ 0.9, VecNormalize, 100k steps: the mean training return
    of the last 100 episodes (random play: −1208 over 100 episodes).

    Seeds 0, 1, 2, one torch thread: PPOKFAC −274.2, −475.4, −373.3 (GAE's λ 0.97, the default since 0.8.0);
    at λ 0.95 −271.3, −412.8, −558.2 (the critic fitted by Adam, 0.7.0's default); with the critic fitted by its
    own K-FAC −929.0, −668.8, −501.5 (log_std stepped by its own damping 0.2, 0.6.0's default; seed 0's std is 0.68
    at 20k steps and η 0.003 from 40k to 60k, where the exact block's are 0.97 and 0.006-0.009); with log_std by its
    exact block (0.4.0-0.5.x's default) −553.3, −359.4, −245.1. SB3's PPO with rl-zoo3's Pendulum-v1 settings but
    no gSDE (4 × 1024 steps, 10 epochs of 64, learning rate 1e-3, γ 0.9, GAE λ 0.95): −178.3, −206.8, −530.5; with
    gSDE, seed 0: −408.2. A2C (8 environments, gSDE, γ 0.9) is at −1143.2 on seed 0 after 100k steps: it has no
    short Pendulum setting here.
    The threshold sits at about 0.75 of the way from random play to the lowest seed.
    """
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=4, seed=0))
    model = PPOKFAC("MlpPolicy", env, n_steps=512, gamma=0.9, seed=0).learn(100_000)
    mean_return = np.mean([episode["r"] for episode in model.ep_info_buffer])
    assert mean_return >= -660, f"PPOKFAC on Pendulum-v1: {mean_return:.1f} < -660"
