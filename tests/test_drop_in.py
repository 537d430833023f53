"""The drop-in promise: every SB3 keyword is accepted, and PPOSGD is SB3's PPO with the report's settings."""

import inspect
import warnings

import numpy as np
import pytest
import torch
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.envs import IdentityEnvBox, IdentityEnvMultiDiscrete
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD


@pytest.mark.parametrize("sb3_algo, algo", [(PPO, PPOKFAC), (PPO, PPOSGD), (A2C, ACKTR)])
def test_every_sb3_keyword_is_accepted(sb3_algo, algo):
    for method in ("__init__", "learn"):
        theirs = inspect.signature(getattr(sb3_algo, method)).parameters
        ours = inspect.signature(getattr(algo, method)).parameters
        missing = set(theirs) - set(ours)
        assert not missing, f"{algo.__name__}.{method} lacks {sorted(missing)}"
        ours_order = [name for name in ours if name in theirs]
        assert ours_order == list(theirs), "positional order differs from SB3's"


def test_pposgd_is_ppo_with_the_reports_settings():
    pposgd = PPOSGD("MlpPolicy", "Pendulum-v1", seed=0)
    initial = [p.detach().clone() for p in pposgd.policy.parameters()]
    pposgd.learn(2 * 2048)  # updates at a learning rate of 1.5e-4 (half way), then 0
    ppo = PPO(
        "MlpPolicy",
        "Pendulum-v1",
        learning_rate=LinearSchedule(3e-4, 0.0, 1.0),
        n_steps=2048,
        batch_size=64,
        n_epochs=10,
        gamma=0.99,
        gae_lambda=0.95,
        clip_range=0.2,
        seed=0,
    )
    ppo.learn(2 * 2048)
    assert PPOSGD.train is PPO.train
    assert not torch.equal(initial[0], next(pposgd.policy.parameters()))
    for a, b in zip(pposgd.policy.parameters(), ppo.policy.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert pposgd.policy.optimizer.param_groups[0]["lr"] == ppo.policy.optimizer.param_groups[0]["lr"] == 0.0


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
def test_a_subclass_whose_constructor_takes_kwargs_builds_trains_and_loads(algo, tmp_path):
    class Custom(algo):  # type: ignore[misc, valid-type]
        def __init__(self, *args, my_option: int = 1, **kwargs):
            self.my_option = my_option
            super().__init__(*args, **kwargs)

    model = Custom("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0)
    with pytest.warns(UserWarning, match="vf_coef"):  # the joint-only weight set with the critic apart is still told
        Custom("MlpPolicy", "Pendulum-v1", n_steps=64, vf_coef=0.9)
    model.learn(64)
    model.save(tmp_path / "model.zip")
    assert Custom.load(tmp_path / "model.zip").my_option == 1


@pytest.mark.parametrize("n_envs", [1, 2, 3])
def test_one_step_rollouts_that_sb3_accepts_build_and_train_without_a_mini_batch_warning(n_envs):
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env("Pendulum-v1", n_envs=n_envs)
    normalize = n_envs > 1  # a one-sample rollout cannot be normalized; SB3 rejects it, and so do we
    PPO("MlpPolicy", env, n_steps=1, batch_size=n_envs, normalize_advantage=normalize)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = PPOKFAC("MlpPolicy", env, n_steps=1, normalize_advantage=normalize, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(3 * n_envs)
    assert model.batch_size is None and model.policy.optimizer.steps == 3 * model.n_epochs
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters()))
    if not normalize:
        return
    with pytest.raises(AssertionError, match="n_steps \\* n_envs` must be greater than 1"):
        PPO("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=1), n_steps=1, batch_size=2)
    with pytest.raises(AssertionError, match="n_steps \\* n_envs` must be greater than 1"):
        PPOKFAC("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=1), n_steps=1)


def test_acktr_takes_one_step_rollouts_as_a2c_does_and_rejects_normalizing_one_advantage():
    from stable_baselines3.common.env_util import make_vec_env

    A2C("MlpPolicy", "Pendulum-v1", n_steps=1).learn(3)
    for n_envs, normalize in [(1, False), (2, True)]:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a NaN advantage would warn in torch's std()
            model = ACKTR("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=n_envs), n_steps=1, normalize_advantage=normalize)
            model.learn(3 * n_envs)
        assert model.policy.optimizer.steps == 3 and model.policy.optimizer.skipped_steps == 0
    with pytest.raises(ValueError, match="ACKTR: invalid n_steps=1 with one environment and normalize_advantage=True"):
        ACKTR("MlpPolicy", "Pendulum-v1", n_steps=1)  # ACKTR normalizes by default (A2C does not)


def test_numpy_scalars_are_taken_as_sb3_takes_them_and_bools_are_not_counts(tmp_path):
    import numpy as np

    kwargs = dict(n_epochs=np.int64(2), batch_size=np.int64(32), ent_coef=np.float32(0.01))
    PPO("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs).learn(64)
    model = PPOKFAC(
        "MlpPolicy",
        "Pendulum-v1",
        n_steps=64,
        seed=0,
        n_critic_epochs=np.int64(3),
        critic_batch_size=np.int64(32),
        critic_learning_rate=np.float32(1e-3),
        kfac_kwargs=dict(damping=np.float32(0.02), inv_update_freq=np.int64(5)),
        **kwargs,
    )
    model.learn(64)
    assert model.policy.optimizer.steps == 2 * 2 and model.policy.optimizer.param_groups[0]["damping"] == np.float32(0.02)
    assert model.critic_optimizer.param_groups[0]["lr"] == np.float32(1e-3)
    model.save(tmp_path / "model.zip")
    PPOKFAC.load(tmp_path / "model.zip", env=model.get_env()).learn(64)
    ACKTR("MlpPolicy", "Pendulum-v1", n_steps=16, ent_coef=np.float32(0.01), vf_coef=np.float64(0.5)).learn(16)
    with pytest.raises(ValueError, match="PPOKFAC: invalid n_epochs=True; allowed: an int >= 1"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_epochs=True)


@pytest.mark.parametrize("algo, sb3", [(PPOKFAC, PPO), (ACKTR, A2C)])
@pytest.mark.parametrize("env_class", [IdentityEnvBox, IdentityEnvMultiDiscrete])
@pytest.mark.parametrize("critic_fit", ["auto", "adam", "kfac", "joint"])
def test_building_a_model_leaves_the_seeded_random_streams_as_sb3_s_own_leaves_them(algo, sb3, env_class, critic_fit):
    """SB3's identity environments draw their states from their observation space, which SB3 seeds, and every
    policy's initialization draws from torch's generator: after building ours and SB3's with the same seed, the
    first observations and torch's and NumPy's generators are the same, however ``critic_fit`` is spelled."""
    streams = []
    for cls, kwargs in ((sb3, {}), (algo, dict(critic_fit=critic_fit))):
        env = DummyVecEnv([lambda: Monitor(env_class(5) if env_class is IdentityEnvMultiDiscrete else env_class(eps=0.5))])
        cls("MlpPolicy", env, n_steps=64, seed=0, **kwargs)
        observations = [env.reset()] + [env.step([env.action_space.sample()])[0] for _ in range(3)]
        streams.append((np.concatenate(observations), torch.random.get_rng_state(), np.random.get_state()[1]))
    (obs, torch_state, numpy_state), (our_obs, our_torch_state, our_numpy_state) = streams
    np.testing.assert_array_equal(obs, our_obs)
    assert torch.equal(torch_state, our_torch_state)
    np.testing.assert_array_equal(numpy_state, our_numpy_state)


@pytest.mark.parametrize("algo, sb3", [(PPOKFAC, PPO), (ACKTR, A2C)])
@pytest.mark.parametrize("env_id", ["Pendulum-v1", "CartPole-v1"])
def test_a_model_just_built_deep_copies_as_sb3_s_own_does(algo, sb3, env_id):
    """Finding which parameters each head reaches runs the policy once at construction; the action distribution it
    leaves behind must be SB3's untouched one, not one holding that probe's graph (which ``copy.deepcopy`` refuses)."""
    import copy

    reference = sb3("MlpPolicy", env_id, n_steps=64, seed=0)
    model = algo("MlpPolicy", env_id, n_steps=64, seed=0)
    assert vars(model.policy.action_dist).keys() == vars(reference.policy.action_dist).keys()
    copied = copy.deepcopy(model)
    for original, twin in zip(model.policy.parameters(), copied.policy.parameters()):
        assert torch.equal(original, twin) and original is not twin
