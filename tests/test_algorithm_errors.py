"""Bad input to the algorithms: a ValueError naming the argument, or a warning for what K-FAC does not use."""

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_kfac import ACKTR, PPOKFAC, KFACOptimizer, VecNormalizeGuard
from sb3_kfac.common.critic import split_parameters


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(learning_rate=0.0), "learning_rate"),
        (dict(learning_rate=-0.1), "learning_rate"),
        (dict(learning_rate="fast"), "learning_rate"),
        (dict(learning_rate=lambda progress: progress - 1.0), "learning_rate"),
        (dict(vf_fisher_coef=-1.0), "vf_fisher_coef"),
        (dict(max_grad_norm=0.0), "max_grad_norm"),
        (dict(adaptive_lr_kwargs=dict(delta=0.0)), "delta"),
        (dict(adaptive_lr_kwargs=dict(factor=0.5)), "factor"),
        (dict(kfac_kwargs=dict(damping=-1.0)), "damping"),
        (dict(kfac_kwargs=dict(kl_clip=0.0)), "kl_clip"),
        (dict(learning_rate=float("inf")), "learning_rate"),
        (dict(learning_rate=float("nan")), "learning_rate"),
        (dict(learning_rate=lambda progress: float("inf")), "learning_rate"),
        (dict(ent_coef=float("nan")), "ent_coef"),
        (dict(vf_coef=float("inf")), "vf_coef"),
        (dict(vf_coef=-1.0), "vf_coef"),
        (dict(vf_fisher_coef=float("inf")), "vf_fisher_coef"),
        (dict(kfac_kwargs=dict(damping=float("inf"))), "damping"),
        (dict(kfac_kwargs=dict(weight_decay=float("nan"))), "weight_decay"),
        (dict(kfac_kwargs=dict(damping=0.0, weight_decay=0.0)), "kfac_kwargs damping"),
        (dict(critic_fit="kfac", critic_kfac_kwargs=dict(damping=0.0, weight_decay=0.0)), "critic_kfac_kwargs damping"),
    ],
)
@pytest.mark.fault(
    family="settings",
    fault=(
        "A value out of range or not finite: `learning_rate` ≤ 0, inf or NaN (or a schedule starting there), "
        "`ent_coef` NaN, `vf_coef` inf or < 0, `vf_fisher_coef` inf, a K-FAC damping, KL clip or weight decay"
        " out of range, damping 0 with weight decay 0, δ ≤ 0"
    ),
    outcome="`ValueError` naming the argument and its allowed values, before anything is built",
)
def test_invalid_values_name_the_argument(algo, kwargs, name):
    with pytest.raises(ValueError, match=rf"invalid {name}=.*allowed"):
        algo("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)


@pytest.mark.parametrize("n_epochs", [0, -1, 1.5])
@pytest.mark.fault(
    family="settings",
    fault="`n_epochs` 0, −1 or 1.5",
    outcome="`ValueError` naming it and the allowed values",
)
def test_invalid_epochs(n_epochs):
    with pytest.raises(ValueError, match="invalid n_epochs=.*allowed: an int >= 1"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_epochs=n_epochs)


@pytest.mark.fault(
    family="settings",
    fault="`batch_size` 0, or 1 with normalized advantages",
    outcome="`ValueError` naming it and the allowed values",
)
def test_invalid_batch_size():
    with pytest.raises(ValueError, match="invalid batch_size=1 with normalize_advantage=True"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", batch_size=1)
    with pytest.raises(ValueError, match="invalid batch_size=0"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", batch_size=0)


@pytest.mark.fault(
    family="settings",
    fault="`batch_size=1` with `normalize_advantage=False` (SB3's PPO accepts it)",
    outcome="accepted, with a warning; K-FAC steps on one sample each",
)
def test_batch_size_one_without_advantage_normalization_is_accepted_as_by_sb3_ppo():
    with pytest.warns(UserWarning, match="batch_size=1 gives every K-FAC step the curvature of one sample"):
        model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=8, batch_size=1, normalize_advantage=False, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(8)  # 8 one-sample K-FAC steps per epoch
    assert model.policy.optimizer.steps == 16
    assert any(not torch.equal(a, p) for a, p in zip(before, model.policy.parameters()))


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.fault(
    family="settings",
    fault="an unknown `kfac_kwargs` key (`lr`)",
    outcome="`ValueError` listing the allowed keys, and saying where the learning rate goes",
)
def test_unknown_kfac_kwargs_name_the_allowed_ones(algo):
    with pytest.raises(ValueError, match=r"unknown kfac_kwargs key 'lr'; allowed: .*damping.*the learning rate is"):
        algo("MlpPolicy", "Pendulum-v1", kfac_kwargs=dict(lr=0.1))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            dict(kfac_kwargs="dict(damping=0.1)"),
            "invalid kfac_kwargs='dict(damping=0.1)'; allowed: a dict (a 'dict(...)' string",
        ),
        (dict(kfac_kwargs=dict(damping="0.1")), "invalid damping='0.1'; allowed: a finite float >= 0"),
        (dict(kfac_kwargs=dict(momentum="0.9")), "invalid momentum='0.9'; allowed: a float in [0, 1)"),
        (dict(kfac_kwargs=dict(dampin=0.1)), "unknown kfac_kwargs key 'dampin' (did you mean 'damping'?)"),
        (dict(adaptive_lr_kwargs=dict(detla=0.01)), "unknown adaptive_lr_kwargs key 'detla' (did you mean 'delta'?)"),
        (dict(adaptive_lr_kwargs=[("delta", 0.01)]), "invalid adaptive_lr_kwargs=[('delta', 0.01)]; allowed: a dict"),
    ],
)
@pytest.mark.fault(
    family="settings",
    fault=(
        "`kfac_kwargs` as a `'dict(...)'` string in Python, a number given as a string, a typo in "
        "`kfac_kwargs` or `adaptive_lr_kwargs`"
    ),
    outcome="`ValueError` that says what to pass; a typo gets the closest key",
)
def test_misshapen_settings_get_a_message_that_says_what_to_pass(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)


@pytest.mark.fault(
    family="settings",
    fault="a policy class that is not actor-critic (`DQNPolicy`)",
    outcome="`ValueError` naming it, before SB3 fails building it",
)
def test_a_policy_that_is_not_actor_critic_is_named_before_sb3_builds_it():
    from stable_baselines3.dqn.policies import DQNPolicy

    with pytest.raises(ValueError, match="invalid policy=DQNPolicy; allowed: an SB3 ActorCriticPolicy"):
        PPOKFAC(DQNPolicy, "CartPole-v1")


class MaskingPolicy(ActorCriticPolicy):
    """Action 1 forbidden, by overriding the methods that build the distribution (what SB3's PPO trains as written)."""

    def _get_action_dist_from_latent(self, latent_pi):
        distribution = super()._get_action_dist_from_latent(latent_pi)
        logits = distribution.distribution.logits.clone()
        logits[:, 1] = -1e8
        return self.action_dist.proba_distribution(action_logits=logits)


class LoggingForwardPolicy(ActorCriticPolicy):
    def forward(self, obs, deterministic=False):
        return super().forward(obs, deterministic)


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.parametrize(
    "policy, overridden", [(MaskingPolicy, "_get_action_dist_from_latent"), (LoggingForwardPolicy, "forward")]
)
def test_a_policy_that_overrides_how_it_acts_is_refused_by_name(algo, policy, overridden):
    from stable_baselines3 import PPO

    PPO(policy, "CartPole-v1", n_steps=64, batch_size=64).learn(64)  # SB3's loss goes through the override
    with pytest.raises(ValueError, match=f"{algo.__name__}: invalid policy={policy.__name__}: it overrides {overridden}\\."):
        algo(policy, "CartPole-v1", n_steps=64)


class FrozenPolicy(ActorCriticPolicy):
    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self.requires_grad_(False)


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
def test_policy_without_trainable_parameters(algo):
    with pytest.raises(ValueError, match=f"{algo.__name__}: KFACOptimizer: model has no trainable parameters"):
        algo(FrozenPolicy, "Pendulum-v1", n_steps=64)


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
def test_optimizer_in_policy_kwargs_warns_and_kfac_is_used(algo):
    policy_kwargs = dict(optimizer_class=torch.optim.SGD, optimizer_kwargs=dict(momentum=0.5))
    with pytest.warns(UserWarning) as record:
        model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, policy_kwargs=policy_kwargs)
    messages = [str(w.message) for w in record]
    assert any("policy_kwargs['optimizer_class'] is not used" in m and "kfac_kwargs" in m for m in messages)
    assert any("policy_kwargs['optimizer_kwargs'] is not used" in m for m in messages)
    assert isinstance(model.policy.optimizer, KFACOptimizer)
    model.learn(64)


def test_rms_prop_warns_and_kfac_is_used():
    with pytest.warns(UserWarning, match="use_rms_prop and rms_prop_eps are not used"):
        model = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64, use_rms_prop=True)
    assert isinstance(model.policy.optimizer, KFACOptimizer)
    assert "optimizer_class" not in model.policy_kwargs
    model.learn(64)


def test_defaults_warn_about_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PPOKFAC("MlpPolicy", "Pendulum-v1")
        ACKTR("MlpPolicy", "Pendulum-v1")


def test_max_grad_norm_clips_the_gradient_before_preconditioning():
    """SB3's meaning, applied before K-FAC: the step's gradient has at most this norm (baselines ignored it)."""
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, max_grad_norm=1e-3)
    norms = []
    real_step = model.policy.optimizer.step

    def step(*args, **kwargs):
        grads = [p.grad for p in model.policy.parameters() if p.grad is not None]
        norms.append(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads])).item())
        return real_step(*args, **kwargs)

    model.policy.optimizer.step = step
    model.learn(128)
    assert len(norms) == 4
    assert max(norms) <= 1e-3 * (1 + 1e-5)


@pytest.mark.parametrize("learning_rate", [2.0, 1e-9])
@pytest.mark.fault(
    family="settings",
    fault="`learning_rate` outside the KL rule's `[min_lr, max_lr]`",
    outcome="a warning: the first adaptation brings it inside",
)
def test_a_learning_rate_outside_the_kl_rule_s_bounds_is_told(learning_rate):
    with pytest.warns(UserWarning, match=rf"learning_rate={learning_rate} is outside the KL rule's \[min_lr, max_lr\]"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, learning_rate=learning_rate)


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.parametrize("critic_fit", ["auto", "joint"])
@pytest.mark.fault(
    family="numerical",
    fault="every K-FAC step of many updates skipped (NaN advantages)",
    outcome=(
        "after 10 updates in a row, `learn()` raises an error naming the last reason; the actor's parameters are as they "
        "were (a critic fitted apart goes on fitting the finite returns)"
    ),
)
def test_training_that_only_skips_steps_stops_with_an_error_that_says_why(algo, critic_fit):
    class PoisonedAdvantages(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.model.rollout_buffer.advantages[:] = np.nan  # every gradient is NaN from here on

    model = algo("MlpPolicy", "Pendulum-v1", n_steps=16, seed=0, critic_fit=critic_fit)
    model.learn(16)  # one good update first
    actor, critic = split_parameters(model.policy) if model.critic_fit != "joint" else (list(model.policy.parameters()), [])
    before = [p.detach().clone() for p in actor]
    with pytest.raises(RuntimeError, match=r"every K-FAC step of the last 10 updates was skipped \(non-finite gradient"):
        model.learn(16 * 20, callback=PoisonedAdvantages(), reset_num_timesteps=False)
    assert model.num_timesteps == 16 * 11  # it stopped at the tenth poisoned update, not at the end
    assert all(torch.equal(a, p) for a, p in zip(before, actor))
    assert all(torch.isfinite(p).all() for p in critic)


@pytest.mark.parametrize("critic_fit", ["kfac", "adam"])
@pytest.mark.fault(
    family="numerical",
    fault="the value targets of every rollout NaN (a critic fitted apart)",
    outcome=(
        "each critic step is skipped (Adam's too: its moments and the critic stay finite); after 10 updates in a row, "
        "`learn()` raises an error saying that the critic's fit took no step"
    ),
)
def test_a_critic_fit_that_only_skips_steps_stops_with_an_error_and_stays_finite(critic_fit):
    class PoisonedReturns(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.model.rollout_buffer.returns[:] = np.nan  # after the advantages: the actor's update is untouched

    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=16, seed=0, critic_fit=critic_fit)
    model.learn(16)
    _, critic = split_parameters(model.policy)
    before = [p.detach().clone() for p in critic]
    reason = r"non-finite gradient" if critic_fit == "kfac" else r"Adam's gradient is not finite"
    with pytest.raises(RuntimeError, match=rf"every step of the critic's fit in the last 10 updates was skipped \({reason}"):
        model.learn(16 * 20, callback=PoisonedReturns(), reset_num_timesteps=False)
    assert model.num_timesteps == 16 * 11
    assert all(torch.equal(a, p) for a, p in zip(before, critic))
    if critic_fit == "adam":
        moments = [t for state in model.critic_optimizer.state.values() for t in state.values() if torch.is_tensor(t)]
        assert moments and all(torch.isfinite(t).all() for t in moments)


@pytest.mark.fault(
    family="numerical",
    fault="observations ×1e30 from the start (every curvature recording overflows)",
    outcome="no crash: the steps are skipped as having no finite curvature yet, and training stops after 10 updates saying so",
)
def test_observations_whose_curvature_is_never_finite_stop_training_with_the_reason():
    """Observations ×1e30 from the start: A = mean x xᵀ overflows at every recording, so no step is ever taken."""
    import gymnasium as gym
    from gymnasium.wrappers import TransformObservation

    env = gym.make("Pendulum-v1")
    space = gym.spaces.Box(-np.inf, np.inf, env.observation_space.shape, np.float32)
    env = TransformObservation(env, lambda obs: (obs * 1e30).astype(np.float32), space)
    model = PPOKFAC("MlpPolicy", env, n_steps=16, seed=0)
    with pytest.raises(RuntimeError, match="no finite curvature recorded yet for 'mlp_extractor.policy_net.0'"):
        model.learn(16 * 20)
    assert model.num_timesteps == 16 * 10


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.fault(
    family="numerical",
    fault="`VecNormalize` statistics that are NaN before training (a file saved after the poison)",
    outcome="`learn()` raises an error before the first rollout: nothing finite to put them back to; the parameters untouched",
)
def test_vecnormalize_statistics_poisoned_before_training_are_an_error(algo):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    env = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    env.ret_rms.var[...] = np.nan
    model = algo("MlpPolicy", env, n_steps=16, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    with pytest.raises(
        ValueError, match="VecNormalizeGuard: invalid VecNormalize statistics ret_rms: not finite before training"
    ):
        model.learn(32)
    assert model.num_timesteps == 0
    assert all(torch.equal(a, p) for a, p in zip(before, model.policy.parameters()))


@pytest.mark.fault(
    family="numerical",
    fault="a `VecNormalizeGuard` passed to a second `learn()` after `set_env()` to statistics that are not finite",
    outcome="`learn()` raises an error naming the statistic, as for a first call: nothing of the old environment is put back",
)
def test_a_guard_used_again_checks_the_environment_of_the_new_learn_call():
    """A guard passed to a second learn() after set_env() to poisoned statistics: what it saved for the first
    environment is not what the new one's statistics go back to."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    guard = VecNormalizeGuard()
    model = PPOKFAC("MlpPolicy", VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")])), n_steps=16, seed=0)
    model.learn(32, callback=guard)
    poisoned = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    poisoned.obs_rms.mean[0] = np.inf
    model.set_env(poisoned)
    with pytest.raises(ValueError, match="statistics obs_rms: not finite before training"):
        model.learn(32, callback=guard, reset_num_timesteps=False)
    assert model.num_timesteps == 32


@pytest.mark.fault(
    family="numerical",
    fault="a NaN `ret_rms` under `VecNormalize(norm_reward=False)`, or a NaN reward reaching it",
    outcome="training runs (it scales nothing); a poisoned `ret_rms` is put back, so the saved statistics stay finite",
)
def test_statistics_that_normalize_nothing_are_no_error_and_a_nan_reward_leaves_them_finite(tmp_path):
    """Without reward scaling a NaN ``ret_rms`` scales nothing: training runs. A NaN reward that reaches the
    ``ret_rms`` VecNormalize still updates (and saves) is put back all the same."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    loaded_nan = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_reward=False)
    loaded_nan.ret_rms.var[...] = np.nan
    model = PPOKFAC("MlpPolicy", loaded_nan, n_steps=16, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(48)
    assert model.num_timesteps == 48
    assert any(not torch.equal(a, p) for a, p in zip(before, model.policy.parameters()))

    class NaNRewardAt(gym.Wrapper):
        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.count = getattr(self, "count", 0) + 1
            return obs, float("nan") if self.count == 20 else reward, terminated, truncated, info

    env = VecNormalize(DummyVecEnv([lambda: NaNRewardAt(gym.make("Pendulum-v1"))]), norm_reward=False)
    PPOKFAC("MlpPolicy", env, n_steps=16, seed=0).learn(48)
    env.save(tmp_path / "vecnormalize.pkl")
    saved = VecNormalize.load(tmp_path / "vecnormalize.pkl", DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    assert np.isfinite(saved.ret_rms.var).all() and np.isfinite(saved.ret_rms.mean).all()


class PoisonedStepAt(gym.Wrapper):
    """At its ``at``-th step, ``reward`` instead of the real reward, or every observation entry ``observation``."""

    def __init__(self, env: gym.Env, at: int, reward: float | None = None, observation: float | None = None) -> None:
        super().__init__(env)
        self.at, self.count, self.reward, self.observation = at, 0, reward, observation

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.count += 1
        if self.count == self.at:
            obs = obs if self.observation is None else np.full_like(obs, self.observation)
            reward = reward if self.reward is None else self.reward
        return obs, reward, terminated, truncated, info


@pytest.mark.fault(
    family="numerical",
    fault="one NaN or inf reward under `VecNormalize` (alone, it would make the return variance NaN for good)",
    outcome=(
        "the poisoned statistics are rejected and kept as they were, with a warning; the poisoned update is skipped "
        "and training goes on; nothing non-finite in the parameters (the critic's by K-FAC or by Adam) or the saved "
        "statistics"
    ),
)
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
@pytest.mark.parametrize("critic_fit", ["auto", "adam"])
def test_a_nan_reward_under_vecnormalize_is_rejected_and_training_goes_on(bad, critic_fit, tmp_path, caplog):
    env = VecNormalize(DummyVecEnv([lambda: PoisonedStepAt(gym.make("Pendulum-v1"), at=40, reward=bad)]))
    model = PPOKFAC("MlpPolicy", env, n_steps=16, seed=0, critic_fit=critic_fit)
    model.learn(16 * 3)  # the poison is in the third rollout
    after_poison = [p.detach().clone() for p in model.policy.parameters()]
    assert "VecNormalizeGuard: non-finite VecNormalize statistics" in caplog.text
    assert model.policy.optimizer.skipped_steps >= 1
    model.learn(16 * 10, reset_num_timesteps=False)
    assert model.num_timesteps == 16 * 13  # no stop: training went on
    assert any(not torch.equal(a, p) for a, p in zip(after_poison, model.policy.parameters()))
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())
    env.save(tmp_path / "vecnormalize.pkl")
    saved = VecNormalize.load(tmp_path / "vecnormalize.pkl", DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    assert np.isfinite(saved.ret_rms.var).all() and np.isfinite(saved.obs_rms.var).all()


@pytest.mark.fault(
    family="numerical",
    fault="one NaN observation under `VecNormalize` (it would poison the observation statistics for good)",
    outcome=(
        "the statistics are put back as they were, then `learn()` raises an error naming the environment and the step "
        "(the policy cannot act on it); the parameters and the saved statistics stay finite"
    ),
)
@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
def test_a_nan_observation_under_vecnormalize_is_an_error_that_names_the_environment(algo, tmp_path):
    env = VecNormalize(
        DummyVecEnv(
            [lambda: gym.make("Pendulum-v1"), lambda: PoisonedStepAt(gym.make("Pendulum-v1"), at=40, observation=np.nan)]
        )
    )
    model = algo("MlpPolicy", env, n_steps=16, seed=0)
    with pytest.raises(ValueError, match="invalid observation from environment 1 at step 80: not finite"):
        model.learn(16 * 2 * 5)
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())
    env.save(tmp_path / "vecnormalize.pkl")
    saved = VecNormalize.load(tmp_path / "vecnormalize.pkl", DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    assert np.isfinite(saved.obs_rms.mean).all() and np.isfinite(saved.obs_rms.var).all()


@pytest.mark.parametrize("poisoned", ["advantages", "returns"])
@pytest.mark.parametrize("critic_fit", ["kfac", "adam"])
def test_one_update_with_a_step_between_stalled_ones_starts_the_count_again(poisoned, critic_fit):
    """9 updates that skip every step, 1 that does not, 9 more: no 10 in a row, so training goes on (the actor's count
    with NaN advantages, the critic's with NaN value targets)."""

    class PoisonedButOne(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.rollouts = getattr(self, "rollouts", 0) + 1
            if self.rollouts != 10:
                getattr(self.model.rollout_buffer, poisoned)[:] = np.nan

    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=16, seed=0, critic_fit=critic_fit)
    model.learn(16)
    model.learn(16 * 19, callback=PoisonedButOne(), reset_num_timesteps=False)
    assert model.num_timesteps == 16 * 20
    stalled = model.skipped_updates if poisoned == "advantages" else model.critic_skipped_updates
    assert stalled == 9
