"""The report's learning-rate rule: KL >= 2δ -> η/1.5, KL <= δ/2 -> 1.5η, measured after every update."""

import copy

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import LinearSchedule

from sb3_kfac import ACKTR, PPOKFAC, KLAdaptiveLR


@pytest.mark.parametrize(
    "kl, expected",
    [
        (0.0041, 0.02),  # above the band
        (0.004, 0.02),  # at 2δ: decrease
        (0.0039, 0.03),  # inside
        (0.0011, 0.03),  # inside
        (0.001, 0.045),  # at δ/2: increase
        (0.0, 0.045),  # below
    ],
)
def test_rule_around_the_band(kl, expected):
    assert KLAdaptiveLR(delta=0.002).adapted(0.03, kl) == pytest.approx(expected)


def test_a_scheduled_delta_is_read_at_the_update_s_progress():
    rule = KLAdaptiveLR(delta=LinearSchedule(0.02, 0.0, 1.0))
    assert rule.adapted(0.03, 0.015, progress_remaining=1.0) == pytest.approx(0.03)  # δ 0.02: inside [0.01, 0.04]
    assert rule.adapted(0.03, 0.015, progress_remaining=0.25) == pytest.approx(0.02)  # δ 0.005: above 2δ
    assert rule.adapted(0.03, 0.004, progress_remaining=0.5) == pytest.approx(0.045)  # δ 0.01: below δ/2
    assert rule.adapted(0.03, 0.0, progress_remaining=0.0) == pytest.approx(0.02)  # δ 0: every update is above 2δ


def test_a_scheduled_delta_is_read_within_0_and_1_and_needs_the_progress():
    rule = KLAdaptiveLR(delta=lambda progress: 0.02 * progress)  # negative below progress 0, unlike SB3's schedules
    assert rule.target(-0.002) == 0.0  # SB3's progress after a run's last rollout, when it is not a whole one
    with pytest.raises(ValueError, match="needs the update's progress_remaining"):
        rule.adapted(0.03, 0.01)
    assert KLAdaptiveLR(delta=np.float32(0.01)).adapted(0.03, 0.01) == pytest.approx(0.03)  # any real number


def test_rule_bounds_and_factor():
    rule = KLAdaptiveLR(delta=0.01, factor=2.0, min_lr=1e-3, max_lr=0.5)
    assert rule.adapted(0.4, 0.0) == 0.5
    assert rule.adapted(1.5e-3, 1.0) == 1e-3
    assert rule.adapted(0.1, 1.0) == pytest.approx(0.05)


class GaussianPolicyKL(BaseCallback):
    """Measures each update's KL independently of the package: the Gaussian's mean and std by hand."""

    def __init__(self, delta, total_timesteps: int):
        super().__init__()
        self.delta = delta
        self.total_timesteps = total_timesteps
        self.before = None
        self.checked = 0
        self.last_lr = None  # the rate of the last update

    def _gaussian(self, policy, obs):
        with torch.no_grad():
            mean = policy.action_net(policy.mlp_extractor.forward_actor(obs))
            return torch.distributions.Normal(mean, policy.log_std.exp().expand_as(mean))

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        obs = torch.as_tensor(self.model.rollout_buffer.observations.reshape(-1, 3))
        lr = self.model.policy.optimizer.param_groups[0]["lr"]
        self.before = (copy.deepcopy(self.model.policy), obs, lr)

    def _on_rollout_start(self) -> None:
        if self.before is None:
            return
        old_policy, obs, lr = self.before
        kl = torch.distributions.kl_divergence(self._gaussian(old_policy, obs), self._gaussian(self.model.policy, obs))
        kl = kl.sum(-1).mean().item()
        # the update just made came after num_timesteps of the run's steps: SB3's progress_remaining, counted here
        delta = self.delta(1 - self.model.num_timesteps / self.total_timesteps) if callable(self.delta) else self.delta
        expected = lr / 1.5 if kl >= 2 * delta else lr * 1.5 if kl <= delta / 2 else lr
        # KLAdaptiveLR runs first, so the rate the next update will use is already set
        assert self.model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(min(max(expected, 1e-8), 1.0))
        assert self.model.kl_after_update == pytest.approx(kl, rel=1e-4, abs=1e-9)
        self.checked += 1
        self.last_lr = self.model.policy.optimizer.param_groups[0]["lr"]


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
# "always-below": far above any KL, since at the η this reaches (0.23) an update's KL can exceed 10 (PPOKFAC with
# log_std by its exact block, 0.4.0-0.5.x's default: 17 at the fifth update), which a δ of 10 would keep η for
@pytest.mark.parametrize(
    "delta", [1e-9, 0.002, 1e6, LinearSchedule(0.02, 0.0, 1.0)], ids=["always-above", "report", "always-below", "annealed"]
)
def test_learning_rate_follows_the_measured_kl(algo, delta):
    model = algo("MlpPolicy", "Pendulum-v1", n_steps=128, seed=1, adaptive_lr_kwargs=dict(delta=delta))
    check = GaussianPolicyKL(delta, 5 * 128)
    model.learn(5 * 128, callback=check)
    assert check.checked == 4  # the fifth update's KL is applied at the end of training
    lr = model.policy.optimizer.param_groups[0]["lr"]
    if callable(delta):  # the fifth update ran at progress 0, where δ is 0: every KL is above 2δ
        assert lr == pytest.approx(max(check.last_lr / 1.5, 1e-8))
    if delta == 1e-9:  # the first updates are above the band (later ones, at a small η, may fall below it)
        assert lr < 0.03 / 1.5**2
    if delta == 1e6:
        assert lr == pytest.approx(0.03 * 1.5**5)


def test_a_user_callback_replaces_the_default_one():
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=128, seed=1)
    model.learn(3 * 128, callback=[KLAdaptiveLR(delta=10.0)])  # always below: x1.5 per update, once per update
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.03 * 1.5**3)


def test_plain_schedule_when_adaptation_is_off():
    schedule = LinearSchedule(0.05, 0.0, 1.0)
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=128, seed=1, learning_rate=schedule, adaptive_lr=False)
    seen = []

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            seen.append((self.model._current_progress_remaining, self.model.policy.optimizer.param_groups[0]["lr"]))

    model.learn(4 * 128, callback=Record())
    for progress, lr in seen[1:]:  # the rate of the update before each rollout: the schedule at its progress
        assert lr == pytest.approx(schedule(progress))
    assert len(seen) == 4
    assert model.policy.optimizer.param_groups[0]["lr"] == 0.0  # the last update ran at progress 0
    assert np.isfinite(model.policy.log_std.item())


def test_schedule_with_adaptation_warns_and_starts_from_its_initial_value():
    with pytest.warns(UserWarning, match="only its initial value"):
        model = PPOKFAC("MlpPolicy", "Pendulum-v1", learning_rate=LinearSchedule(0.05, 0.0, 1.0), n_steps=64)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.05)


def test_kl_adaptive_lr_refuses_an_algorithm_that_overwrites_the_rate():
    with pytest.raises(ValueError, match="PPOKFAC or ACKTR with adaptive_lr=True"):
        PPO("MlpPolicy", "Pendulum-v1", n_steps=64).learn(64, callback=KLAdaptiveLR())
    with pytest.raises(ValueError, match="adaptive_lr=False"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, adaptive_lr=False).learn(64, callback=KLAdaptiveLR())


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(delta=0.0), "delta"),
        (dict(delta=-1.0), "delta"),
        (dict(delta="lin_0.02"), "delta"),  # rl-zoo3's spelling, which its YAML takes: here SB3's schedules
        (dict(delta=LinearSchedule(0.0, 0.0, 1.0)), "delta"),
        (dict(delta=LinearSchedule(0.02, -0.01, 1.0)), "delta"),
        (dict(delta=lambda progress: "small"), "delta"),
        (dict(delta=float("inf")), "delta"),
        (dict(delta=True), "delta"),
        (dict(factor=1.0), "factor"),
        (dict(min_lr=0.0), "min_lr"),
    ],
)
def test_invalid_rule_arguments(kwargs, name):
    with pytest.raises(ValueError, match=f"invalid {name}="):
        KLAdaptiveLR(**kwargs)
    with pytest.raises(ValueError, match=f"invalid {name}="):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, adaptive_lr_kwargs=kwargs)


def test_no_step_no_adaptation():
    """An update whose steps were all skipped leaves the rate alone (its KL is 0 because nothing moved)."""
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0)

    class Poison(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.model.rollout_buffer.advantages[:] = np.nan

    model.learn(2 * 64, callback=Poison())
    assert model.kl_after_update is None
    assert model.policy.optimizer.param_groups[0]["lr"] == 0.03


class HandKL(BaseCallback):
    """Each update's KL(old ‖ new) by hand: a diagonal Gaussian's summed over the action's dimensions, or a
    categorical's from its logits."""

    def __init__(self):
        super().__init__()
        self.before = None
        self.kls: list[tuple[float, float]] = []  # (by hand, as the algorithm measured it)

    def _distribution(self, policy, obs):
        with torch.no_grad():
            out = policy.action_net(policy.mlp_extractor.forward_actor(obs))
            if not hasattr(policy, "log_std"):
                return torch.distributions.Categorical(logits=out)
            return torch.distributions.Normal(out, policy.log_std.exp().expand_as(out))

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        obs = torch.as_tensor(buffer.observations.reshape(buffer.buffer_size * buffer.n_envs, -1)).float()
        self.before = (copy.deepcopy(self.model.policy), obs)

    def _on_rollout_start(self) -> None:
        if self.before is None:
            return
        old_policy, obs = self.before
        old, new = self._distribution(old_policy, obs), self._distribution(self.model.policy, obs)
        kl = torch.distributions.kl_divergence(old, new)
        kl = kl.sum(-1) if kl.dim() > 1 else kl
        self.kls.append((kl.mean().item(), self.model.kl_after_update))


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.parametrize("env_id", ["Reacher-v5", "CartPole-v1"])
def test_the_measured_kl_sums_a_gaussian_s_action_dimensions_and_covers_a_categorical(algo, env_id):
    check = HandKL()
    algo("MlpPolicy", env_id, n_steps=128, seed=1).learn(4 * 128, callback=check)
    assert len(check.kls) == 3 and all(kl > 0 for kl, _ in check.kls)
    for by_hand, measured in check.kls:
        assert measured == pytest.approx(by_hand, rel=1e-4, abs=1e-9)
