"""``free_curvature="auto"``: a Gaussian's state-independent log_std stepped by its gradient over its own damping,
every other free parameter by its exact block; and free_curvature given to the constructor or to ``load``."""

from __future__ import annotations

import pytest
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_kfac import ACKTR, PPOKFAC

AUTO = dict(free_curvature="auto")


def test_auto_steps_log_std_by_its_gradient_over_its_own_damping():
    """Δlog_std = −η·(∇ + wd·θ)/(0.2 + wd), where the layers are damped by 0.01 (no trust region: ν is 1)."""
    kfac_kwargs = dict(free_curvature="auto", momentum=0.0, kl_clip=None)
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, n_epochs=1, seed=0, kfac_kwargs=kfac_kwargs)
    optimizer, log_std = model.kfac_optimizer, model.policy.log_std
    seen = {}
    step = optimizer.step

    def recorded_step(*args, **kwargs):
        seen["before"], seen["lr"] = log_std.detach().clone(), optimizer.param_groups[0]["lr"]
        result = step(*args, **kwargs)
        seen["grad"], seen["after"] = log_std.grad.detach().clone(), log_std.detach().clone()
        return result

    optimizer.step = recorded_step
    model.learn(64)
    group = optimizer.param_groups[0]
    assert (group["damping"], group["free_damping"], group["weight_decay"], group["kl_clip"]) == (1e-2, 0.2, 3e-4, None)
    decayed = seen["grad"] + 3e-4 * seen["before"]
    expected = seen["before"] - seen["lr"] * decayed / (0.2 + 3e-4)
    torch.testing.assert_close(seen["after"], expected, rtol=1e-6, atol=1e-9)


class NormedExtractor(BaseFeaturesExtractor):
    """A features extractor with a LayerNorm: free parameters besides log_std."""

    def __init__(self, observation_space, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.net = nn.Sequential(nn.Linear(observation_space.shape[0], features_dim), nn.LayerNorm(features_dim))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.net(observations)


@pytest.mark.parametrize(
    "kfac_kwargs, kwargs, curvature, free_damping",
    [
        (AUTO, {}, "damping", 0.2),
        (dict(AUTO, free_damping=0.5), {}, "damping", 0.5),
        (AUTO, dict(critic_fit="joint"), "damping", 0.2),  # one optimizer over actor and critic: still log_std alone
        (AUTO, dict(use_sde=True), "exact", None),  # gSDE's log_std: its exact block
        (
            AUTO,
            dict(policy_kwargs=dict(features_extractor_class=NormedExtractor, share_features_extractor=False)),
            "exact",
            None,
        ),
        (dict(free_curvature="exact"), {}, "exact", None),
        (dict(free_curvature="damping"), {}, "damping", None),  # the report's code's: over `damping`
    ],
)
def test_auto_chooses_the_damping_only_for_a_gaussian_s_log_std_alone(kfac_kwargs, kwargs, curvature, free_damping):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, kfac_kwargs=kfac_kwargs, **kwargs)
    optimizer = model.policy.optimizer
    assert optimizer.free_curvature == model.kfac_kwargs["free_curvature"] == curvature
    assert optimizer.param_groups[0]["free_damping"] == model.kfac_kwargs["free_damping"] == free_damping


def test_auto_is_each_algorithm_s_and_a_bad_value_names_it():
    acktr = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64, kfac_kwargs=AUTO)
    assert (acktr.kfac_optimizer.free_curvature, acktr.kfac_optimizer.param_groups[0]["free_damping"]) == ("damping", 0.2)
    assert PPOKFAC("MlpPolicy", "CartPole-v1", n_steps=64, kfac_kwargs=AUTO).kfac_kwargs["free_curvature"] == "exact"
    with pytest.raises(ValueError, match=r"PPOKFAC: invalid kfac_kwargs free_curvature='diagonal'; allowed: one of \('auto'"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", kfac_kwargs=dict(free_curvature="diagonal"))
    # the critic has no log_std: "auto" is the actor's only, named before any environment is built
    critic_only = r"invalid critic_kfac_kwargs free_curvature='auto'; allowed: one of \('exact', 'damping'\) \('auto' is kfac_"
    with pytest.raises(ValueError, match="PPOKFAC: " + critic_only):
        PPOKFAC("MlpPolicy", "no-such-env-v0", critic_fit="kfac", critic_kfac_kwargs=dict(free_curvature="auto"))
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, critic_fit="kfac")
    with pytest.raises(ValueError, match="PPOKFAC: " + critic_only):
        model._apply_loaded_settings({"critic_kfac_kwargs": {"free_curvature": "auto"}})


def test_a_curvature_given_to_load_without_free_damping_damps_by_damping_and_auto_is_resolved(tmp_path):
    PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, kfac_kwargs=AUTO).save(tmp_path / "auto.zip")
    with pytest.warns(UserWarning, match=r"free_curvature 'exact' \(saved: 'damping'\), free_damping None \(saved: 0.2\)"):
        exact = PPOKFAC.load(tmp_path / "auto.zip", kfac_kwargs=dict(free_curvature="exact"))
    assert (exact.kfac_optimizer.free_curvature, exact.kfac_optimizer.param_groups[0]["free_damping"]) == ("exact", None)
    assert (exact.kfac_kwargs["free_curvature"], exact.kfac_kwargs["free_damping"]) == ("exact", None)
    exact.save(tmp_path / "exact.zip")
    with pytest.warns(UserWarning, match=r"free_curvature 'damping' \(saved: 'exact'\), free_damping 0.2 \(saved: None\)"):
        auto = PPOKFAC.load(tmp_path / "exact.zip", kfac_kwargs=AUTO)
    assert (auto.kfac_optimizer.free_curvature, auto.kfac_optimizer.param_groups[0]["free_damping"]) == ("damping", 0.2)
    assert (auto.kfac_kwargs["free_curvature"], auto.kfac_kwargs["free_damping"]) == ("damping", 0.2)


def test_auto_given_to_load_resolves_over_the_one_optimizer_of_a_joint_critic(tmp_path):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, critic_fit="joint", kfac_kwargs=dict(free_curvature="exact"))
    model.save(tmp_path / "joint.zip")
    with pytest.warns(UserWarning, match="free_curvature 'damping'"):
        loaded = PPOKFAC.load(tmp_path / "joint.zip", kfac_kwargs=AUTO)
    assert loaded.critic_fit == "joint" and loaded.critic_optimizer is None
    optimizer = loaded.policy.optimizer
    assert (optimizer.free_curvature, optimizer.param_groups[0]["free_damping"]) == ("damping", 0.2)
