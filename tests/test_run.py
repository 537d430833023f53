"""Short learn() runs: every algorithm with every policy type, action space and network layout."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.envs import (
    FakeImageEnv,
    IdentityEnv,
    IdentityEnvBox,
    IdentityEnvMultiBinary,
    IdentityEnvMultiDiscrete,
    SimpleMultiObsEnv,
)
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD, KFACOptimizer

ALGOS = [PPOKFAC, ACKTR, PPOSGD]
KFAC_ALGOS = [PPOKFAC, ACKTR]


def short_kwargs(algo: type) -> dict:
    kwargs = dict(n_steps=64, seed=0)
    if algo is PPOSGD:
        kwargs["batch_size"] = 32
    return kwargs


def assert_learned(model, before: list[torch.Tensor]) -> None:
    after = [p.detach() for p in model.policy.parameters()]
    assert all(torch.isfinite(p).all() for p in after)
    assert any(not torch.equal(b, a) for b, a in zip(before, after)), "no parameter changed"
    if isinstance(model, (PPOKFAC, ACKTR)):
        assert isinstance(model.policy.optimizer, KFACOptimizer)
        assert model.policy.optimizer.steps > 0
        assert model.policy.optimizer.skipped_steps == 0


def learn(model, steps: int = 128):
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(steps)
    assert_learned(model, before)


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize(
    "env",
    [IdentityEnv(4), IdentityEnvBox(), IdentityEnvMultiDiscrete(3), IdentityEnvMultiBinary(3)],
    ids=["Discrete", "Box", "MultiDiscrete", "MultiBinary"],
)
def test_action_spaces(algo, env):
    learn(algo("MlpPolicy", env, **short_kwargs(algo)))


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("sde_kwargs", [dict(), dict(full_std=False), dict(use_expln=True, squash_output=True)])
def test_gsde(algo, sde_kwargs):
    model = algo("MlpPolicy", "Pendulum-v1", use_sde=True, sde_sample_freq=4, policy_kwargs=sde_kwargs, **short_kwargs(algo))
    learn(model)


@pytest.mark.parametrize("algo", ALGOS)
def test_cnn_policy(algo):
    env = FakeImageEnv(screen_height=40, screen_width=40, n_channels=1, discrete=True)
    model = algo("CnnPolicy", env, policy_kwargs=dict(features_extractor_kwargs=dict(features_dim=32)), **short_kwargs(algo))
    if algo is not PPOSGD:
        names = {h.name for h in model.policy.optimizer.registration.module_helpers}
        assert any("cnn.0" in name for name in names), names  # the convolutions get Kronecker factors
    learn(model)


@pytest.mark.parametrize("algo", ALGOS)
def test_multi_input_policy(algo):
    env = SimpleMultiObsEnv(random_start=True)
    learn(algo("MultiInputPolicy", env, **short_kwargs(algo)))


@pytest.mark.parametrize("algo", KFAC_ALGOS)
@pytest.mark.parametrize(
    "policy_kwargs",
    [
        dict(net_arch=[32, 32], activation_fn=torch.nn.ReLU),  # SB3 2.x: the same sizes for pi and vf
        dict(net_arch=dict(pi=[16], vf=[32, 32]), activation_fn=torch.nn.ELU),
        dict(share_features_extractor=False),
        dict(net_arch=[], ortho_init=False),
    ],
    ids=["list", "separate", "unshared-extractor", "linear"],
)
@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_network_layouts(algo, policy_kwargs, env_id):
    learn(algo("MlpPolicy", env_id, policy_kwargs=policy_kwargs, **short_kwargs(algo)))


class SharedTrunk(torch.nn.Module):
    """A features extractor shared by actor and critic, with a LayerNorm: free parameters other than log_std."""

    def __init__(self, observation_space: gym.Space, features_dim: int = 16) -> None:
        super().__init__()
        self.features_dim = features_dim
        self.net = torch.nn.Sequential(
            torch.nn.Linear(int(np.prod(observation_space.shape)), features_dim), torch.nn.LayerNorm(features_dim)
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


@pytest.mark.parametrize("algo", KFAC_ALGOS)
def test_custom_features_extractor_with_free_parameters(algo):
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Extractor(BaseFeaturesExtractor):
        def __init__(self, observation_space: gym.Space) -> None:
            super().__init__(observation_space, 16)
            self.trunk = SharedTrunk(observation_space)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.trunk(obs)

    with pytest.warns(UserWarning, match="LayerNorm"):
        model = algo("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(features_extractor_class=Extractor), **short_kwargs(algo))
    learn(model)
    # the LayerNorm's parameters got exact per-sample Fisher blocks from the vectorized pass
    free = {h.name for h in model.policy.optimizer.registration.free_helpers}
    assert {"features_extractor.trunk.net.1.weight", "log_std"} <= free
    assert model.policy.optimizer.factors["features_extractor.trunk.net.1.weight"][1].value is not None


@pytest.mark.parametrize("algo", KFAC_ALGOS)
def test_minibatches_and_vec_envs(algo):
    env = DummyVecEnv([lambda: gym.make("CartPole-v1")] * 2)
    kwargs = dict(batch_size=32, n_epochs=3) if algo is PPOKFAC else {}
    model = algo("MlpPolicy", env, n_steps=32, seed=0, **kwargs)
    learn(model)
    if algo is PPOKFAC:
        assert model.policy.optimizer.steps == 2 * 3 * 2  # 2 updates of 3 epochs of 2 batches
    else:
        assert model.policy.optimizer.steps == 2


def test_target_kl_stops_the_update_early(monkeypatch):
    """SB3's target_kl: a batch whose approximate KL exceeds 1.5 * target_kl gets no step, nor do later ones; the
    stopped step's curvature does not enter the factors either."""
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, n_epochs=4, seed=0, target_kl=1e-12)
    merged = []
    merge = model.policy.optimizer.merge_statistics
    monkeypatch.setattr(model.policy.optimizer, "merge_statistics", lambda stats: (merged.append(1), merge(stats)))
    model.learn(2 * 64)
    assert len(merged) == 2  # the two steps taken
    # the first step of each update starts at the rollout's policy (KL 0); the second sees the first's KL
    assert model.policy.optimizer.steps == 2
    assert model._n_updates == 2 * 2  # as in SB3's PPO: the stopping epoch counts


def test_an_sb3_script_with_callbacks_runs_unchanged(tmp_path):
    """EvalCallback, CheckpointCallback, an old-style function callback, predict and evaluate_policy."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    calls = []

    def old_style(locals_, globals_) -> bool:
        calls.append(locals_["self"].num_timesteps)
        return True

    model = PPOKFAC("MlpPolicy", "CartPole-v1", n_steps=64, seed=0)
    callbacks = [
        EvalCallback(Monitor(gym.make("CartPole-v1")), eval_freq=64, n_eval_episodes=2, best_model_save_path=str(tmp_path)),
        CheckpointCallback(save_freq=128, save_path=str(tmp_path), name_prefix="ckpt"),
    ]
    model.learn(256, callback=callbacks)
    model.learn(64, callback=old_style, reset_num_timesteps=False)
    assert calls
    assert (tmp_path / "best_model.zip").exists()
    checkpoint = PPOKFAC.load(tmp_path / "ckpt_256_steps.zip")
    assert checkpoint.policy.optimizer.steps == 6  # saved at the 4th rollout's last step: 3 updates of 2 epochs
    action, _ = checkpoint.predict(np.zeros(4, dtype=np.float32), deterministic=True)
    assert action in (0, 1)
    mean_reward, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=2)
    assert mean_reward > 0
