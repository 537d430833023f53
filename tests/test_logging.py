"""Logged keys: all of SB3's PPO (or A2C) train/* keys plus K-FAC's; TensorBoard run names."""

import math
import os

import pytest
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.logger import KVWriter, Logger

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD

KFAC_KEYS = {"train/kl", "train/trust_scale", "train/skipped_steps", "train/eigh_failures", "train/learning_rate"}


class KeyRecorder(KVWriter):
    def __init__(self) -> None:
        self.keys: set[str] = set()
        self.values: list[dict] = []

    def write(self, key_values, key_excluded, step=0) -> None:
        self.keys |= set(key_values)
        self.values.append(dict(key_values))


def logged(model, steps: int) -> KeyRecorder:
    recorder = KeyRecorder()
    model.set_logger(Logger(folder=None, output_formats=[recorder]))
    model.learn(steps, log_interval=1)
    return recorder


@pytest.mark.parametrize(
    "sb3_algo, algo, extra",
    [(PPO, PPOKFAC, {}), (PPO, PPOKFAC, dict(clip_range_vf=0.5)), (A2C, ACKTR, {})],
    ids=["PPOKFAC", "PPOKFAC-clip_range_vf", "ACKTR"],
)
def test_sb3_keys_and_kfac_keys(sb3_algo, algo, extra):
    reference = logged(sb3_algo("MlpPolicy", "Pendulum-v1", n_steps=64, **extra), 3 * 64)
    ours = logged(algo("MlpPolicy", "Pendulum-v1", n_steps=64, **extra), 3 * 64)
    train_keys = {k for k in reference.keys if k.startswith("train/")}
    assert train_keys  # SB3 did log some
    missing = (train_keys | KFAC_KEYS) - ours.keys
    assert not missing
    last = ours.values[-1]
    assert last["train/skipped_steps"] == 0 and last["train/eigh_failures"] == 0
    assert 0 < last["train/trust_scale"] <= 1
    assert last["train/kl"] >= 0


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR, PPOSGD])
def test_tensorboard_run_names(algo, tmp_path):
    model = algo(
        "MlpPolicy", "Pendulum-v1", n_steps=64, tensorboard_log=str(tmp_path), **({"batch_size": 32} if algo is PPOSGD else {})
    )
    model.learn(64)
    model.learn(64)
    assert sorted(os.listdir(tmp_path)) == [f"{algo.__name__}_1", f"{algo.__name__}_2"]


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
def test_an_update_that_took_no_step_logs_no_kl_and_no_trust_scale(algo):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from tests.test_algorithm_errors import PoisonedStepAt

    env = DummyVecEnv([lambda: PoisonedStepAt(gym.make("Pendulum-v1"), at=40, reward=float("nan"))])
    model = algo("MlpPolicy", env, n_steps=16, seed=0)
    rows = [row for row in logged(model, 5 * 16).values if "train/trust_scale" in row]  # a row logs the update before
    skipped = [row["train/skipped_steps"] for row in rows]
    assert skipped[0] == skipped[1] == 0 < skipped[2] == skipped[3]  # the poison is in the third rollout
    poisoned = rows.pop(2)
    assert math.isnan(poisoned["train/trust_scale"]) and math.isnan(poisoned["train/kl"])
    assert all(0 < row["train/trust_scale"] <= 1 and row["train/kl"] >= 0 for row in rows)
