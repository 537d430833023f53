"""The critic fitted apart from the actor (critic_fit="kfac" or "adam"): its step against a dense solve on the
critic's blocks alone, the actor untouched by it, the actor's trust region blind to it, save/load, errors."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import set_random_seed
from torch import nn

from sb3_kfac import ACKTR, PPOKFAC, KFACOptimizer, report_settings
from sb3_kfac.common.critic import fit_critic
from sb3_kfac.common.kfac_update import kfac_step
from tests.oracles import damped_kron_solve, homogeneous, kfac_factors, trust_scale
from tests.test_save_load import assert_same_tensors

SMALL = dict(net_arch=dict(pi=[8], vf=[8]))


def small_pendulum(**kwargs) -> PPOKFAC:
    """A seeded PPOKFAC on Pendulum with 64-step rollouts and 8-unit nets, with one rollout collected."""
    return collected(PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, policy_kwargs=SMALL, **kwargs))


def collected(model):
    """A model with one rollout in its buffer, ready for train()."""
    _, callback = model._setup_learn(model.n_steps)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    return model


def layer_matrix(layer: nn.Linear) -> torch.Tensor:
    return torch.cat([layer.weight, layer.bias[:, None]], dim=1)


@pytest.mark.parametrize("weight_decay_mode", ["gradient", "damping"])
def test_kfac_critic_step_equals_a_dense_solve_on_the_critic_blocks_alone(weight_decay_mode):
    # weight decay of the damping's order, so that either mode's terms (wd·θ in the gradient, wd in the damping) show
    damping, weight_decay, lr, kl_clip = 0.1, 0.05, 0.5, 1e-3
    model = small_pendulum(
        critic_fit="kfac",
        critic_learning_rate=lr,
        critic_kfac_kwargs=dict(
            momentum=0.0, damping=damping, weight_decay=weight_decay, weight_decay_mode=weight_decay_mode, kl_clip=kl_clip
        ),
    )
    policy, critic_opt = model.policy, model.critic_optimizer
    # one actor step first, so that the actor's optimizer has momentum, factors and a step count to keep
    whole = next(model.rollout_buffer.get(None))
    kfac_step(policy, policy.optimizer, whole, model._clipped_surrogate(0.2), 0.0)
    assert policy.optimizer.steps == 1 and policy.optimizer.state
    actor_before = {name: p.detach().clone() for name, p in policy.named_parameters() if "value" not in name}
    actor_state = copy.deepcopy(policy.optimizer.state_dict())
    hidden_layer, out_layer = policy.mlp_extractor.value_net[0], policy.value_net

    # oracle in float64: the critic's forward written out, ε drawn as fit_critic draws it, factors from explicit rows
    torch.manual_seed(7)
    eps = torch.randn(len(whole.returns)).double()
    obs, returns = whole.observations.double(), whole.returns.double()
    w1, w2 = layer_matrix(hidden_layer).detach().double(), layer_matrix(out_layer).detach().double()
    inputs1 = homogeneous(obs)
    pre1 = (inputs1 @ w1.T).detach().requires_grad_()
    inputs2 = homogeneous(torch.tanh(pre1))
    pre2 = inputs2 @ w2.T
    values = pre2.flatten()
    noisy = values.detach() + eps
    grad1, grad2 = torch.autograd.grad((values - noisy).pow(2).sum(), [pre1, pre2])
    factors = [kfac_factors(inputs1[:, None], grad1[:, None]), kfac_factors(inputs2.detach()[:, None], grad2[:, None])]
    w1_, w2_ = w1.clone().requires_grad_(), w2.clone().requires_grad_()
    v = (homogeneous(torch.tanh(homogeneous(obs) @ w1_.T)) @ w2_.T).flatten()
    mse_grads = torch.autograd.grad(((returns - v) ** 2).mean(), [w1_, w2_])
    decay = weight_decay if weight_decay_mode == "gradient" else 0.0  # wd·θ in the gradient, or only in the damping
    grads = [g + decay * w for g, w in zip(mse_grads, [w1, w2])]
    directions = [damped_kron_solve(a, g, grad, damping + weight_decay) for (a, g), grad in zip(factors, grads)]
    nu = trust_scale(directions, grads, lr, kl_clip)
    assert nu < 1.0, "the test must exercise the critic's trust region"

    torch.manual_seed(7)
    metrics = fit_critic(policy, critic_opt, model.rollout_buffer, whole, 1, None, model.value_loss)
    # float32 against float64: the steps themselves (not the weights, which are much larger) are compared
    step1 = w1 - layer_matrix(hidden_layer).detach().double()
    step2 = w2 - layer_matrix(out_layer).detach().double()
    torch.testing.assert_close(step1, lr * nu * directions[0], rtol=1e-3, atol=1e-3 * float(step1.abs().max()))
    torch.testing.assert_close(step2, lr * nu * directions[1], rtol=1e-3, atol=1e-3 * float(step2.abs().max()))
    assert critic_opt.last_trust_scale == pytest.approx(nu, rel=1e-3)
    assert set(metrics.metrics()) == {"value_loss", "critic_explained_variance", "critic_skipped_steps"}
    assert (metrics.steps, metrics.skipped_steps, metrics.skip_reason, metrics.stalled) == (1, 0, None, False)
    assert all(p.grad is None for p in critic_opt.param_groups[0]["params"]), "the critic's gradients are spent"
    # the actor: parameters, optimizer state (momentum, factors, η) as they were
    for name, param in policy.named_parameters():
        if name in actor_before:
            torch.testing.assert_close(param.detach(), actor_before[name], rtol=0, atol=0)
    assert_same_tensors(policy.optimizer.state_dict(), actor_state)


def test_adam_critic_fit_is_torch_s_adam_on_shuffled_minibatches_with_a_clipped_gradient():
    lr, epochs, batch_size = 3e-3, 2, 16
    model = small_pendulum(critic_fit="adam", critic_learning_rate=lr, n_critic_epochs=epochs, critic_batch_size=batch_size)
    policy, buffer = model.policy, model.rollout_buffer
    whole = next(buffer.get(None))  # flattens the buffer's arrays in their rollout order
    actor_before = {name: p.detach().clone() for name, p in policy.named_parameters() if "value" not in name}

    # the oracle: the value path copied, torch's Adam (eps 1e-5, as SB3's PPO), SB3's 0.5 clip, minibatches drawn as
    # SB3's RolloutBuffer.get draws them (one permutation per epoch)
    hidden, head = copy.deepcopy(policy.mlp_extractor.value_net), copy.deepcopy(policy.value_net)
    params = [*hidden.parameters(), *head.parameters()]
    adam = torch.optim.Adam(params, lr=lr, eps=1e-5)
    observations = torch.as_tensor(buffer.observations).reshape(len(whole.returns), -1)
    returns = torch.as_tensor(buffer.returns).flatten()
    np.random.seed(11)
    norms = []
    for _ in range(epochs):
        order = np.random.permutation(len(returns))
        for start in range(0, len(returns), batch_size):
            rows = torch.as_tensor(order[start : start + batch_size])
            loss = ((returns[rows] - head(hidden(observations[rows])).flatten()) ** 2).mean()
            adam.zero_grad()
            loss.backward()
            norms.append(float(torch.nn.utils.clip_grad_norm_(params, 0.5)))
            adam.step()
    assert max(norms) > 0.5, "the test must exercise the gradient clip"

    np.random.seed(11)
    fit = fit_critic(policy, model.critic_optimizer, buffer, whole, epochs, batch_size, model.value_loss)
    assert (fit.steps, fit.skipped_steps) == (epochs * len(returns) // batch_size, 0)
    fitted = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    for got, want in zip(fitted, params):
        torch.testing.assert_close(got.detach(), want.detach(), rtol=1e-5, atol=1e-6)
    for name, param in policy.named_parameters():
        if name in actor_before:
            torch.testing.assert_close(param.detach(), actor_before[name], rtol=0, atol=0)


@pytest.mark.parametrize("critic_fit", ["kfac", "adam"])
def test_the_actors_update_ignores_the_critic(critic_fit):
    """Value targets a thousand times larger change the critic's fit, not one bit of the actor's update."""

    def actor_after(scale: float, fit: str) -> tuple[list[torch.Tensor], float]:
        # a gradient-norm clip, and two updates: what the critic's fit leaves behind must not reach the second
        model = PPOKFAC(
            "MlpPolicy", "Pendulum-v1", n_steps=128, seed=0, policy_kwargs=SMALL, critic_fit=fit, max_grad_norm=0.5
        )
        collected(model)
        model.rollout_buffer.returns *= scale
        model.train()
        model.train()
        actor = [p.detach().clone() for name, p in model.policy.named_parameters() if "value" not in name]
        return actor, model.policy.optimizer.last_trust_scale

    def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
        return all(torch.equal(x, y) for x, y in zip(a, b))

    (plain, nu_plain), (scaled, nu_scaled) = actor_after(1.0, critic_fit), actor_after(1000.0, critic_fit)
    assert same(plain, scaled) and nu_plain == nu_scaled
    # in the joint mode the critic's gradient shares the clip and the trust region: the same change moves the actor
    (joint_plain, _), (joint_scaled, _) = actor_after(1.0, "joint"), actor_after(1000.0, "joint")
    assert not same(joint_plain, joint_scaled)


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.parametrize("critic_fit", ["kfac", "adam"])
def test_separate_critic_round_trip_restores_its_optimizer_and_continues_identically(algo, critic_fit, tmp_path):
    model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, policy_kwargs=SMALL, critic_fit=critic_fit, n_critic_epochs=2)
    model.learn(3 * 64)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip")
    assert loaded.critic_fit == critic_fit and type(loaded.critic_optimizer) is type(model.critic_optimizer)
    assert_same_tensors(model.critic_optimizer.state_dict(), loaded.critic_optimizer.state_dict())
    assert_same_tensors(model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict())

    loaded.rollout_buffer = copy.deepcopy(model.rollout_buffer)
    loaded._current_progress_remaining = model._current_progress_remaining
    for m in (model, loaded):
        m.set_logger(model.logger)
        set_random_seed(3)  # numpy shuffles the batch, torch samples the Fisher's actions and ε
        m.train()
    assert_same_tensors(model.policy.state_dict(), loaded.policy.state_dict())


class LinearExtractor(BaseFeaturesExtractor):
    def __init__(self, observation_space: gym.Space) -> None:
        super().__init__(observation_space, features_dim=4)
        self.linear = nn.Linear(observation_space.shape[0], 4)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(observations)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(critic_fit="sgd"), "invalid critic_fit='sgd'; allowed: one of \\('auto', 'joint', 'kfac', 'adam'\\)"),
        (
            dict(critic_fit="joint", critic_learning_rate=1e-3),
            "invalid critic_learning_rate=0.001; allowed: None with critic_fit='joint'",
        ),
        (dict(critic_fit="joint", n_critic_epochs=5), "invalid n_critic_epochs=5; allowed: None with critic_fit='joint'"),
        (dict(critic_fit="adam", critic_kfac_kwargs={}), "invalid critic_kfac_kwargs=\\{\\}; allowed: None unless"),
        # PPOKFAC's "auto" fits its critic by Adam: K-FAC settings for it would not be used
        (dict(critic_kfac_kwargs=dict(damping=0.3)), "invalid critic_kfac_kwargs=.*; allowed: None unless critic_fit='kfac'$"),
        (dict(critic_fit="adam", critic_learning_rate=0.0), "invalid critic_learning_rate=0.0; allowed: a finite float > 0"),
        (dict(critic_fit="kfac", critic_learning_rate=float("inf")), "invalid critic_learning_rate=inf"),
        (dict(critic_fit="kfac", n_critic_epochs=0), "invalid n_critic_epochs=0; allowed: an int >= 1"),
        (dict(critic_fit="adam", critic_batch_size=1), "invalid critic_batch_size=1; allowed: an int >= 2"),
        (dict(critic_fit="kfac", critic_kfac_kwargs=dict(dampnig=0.9)), "unknown critic_kfac_kwargs key 'dampnig'"),
        (dict(critic_fit="kfac", critic_kfac_kwargs=dict(damping=-1.0)), "invalid damping=-1.0"),
        (
            dict(critic_fit="adam", policy_kwargs=dict(features_extractor_class=LinearExtractor)),
            "shares no parameter with the actor; shared: \\['features_extractor.linear.weight'",
        ),
    ],
)
@pytest.mark.fault(
    family="settings",
    fault=(
        "bad critic settings: an unknown `critic_fit`, critic settings with the joint critic, a critic "
        "learning rate ≤ 0 or inf, 0 critic epochs, a typo in `critic_kfac_kwargs`, a features extractor "
        "shared by actor and critic"
    ),
    outcome="`ValueError` naming the argument; a shared extractor names the shared parameters and the two ways out",
)
def test_bad_critic_settings_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)


def test_a_shared_extractor_is_fine_once_it_is_not_shared():
    model = PPOKFAC(
        "MlpPolicy",
        "Pendulum-v1",
        n_steps=64,
        critic_fit="adam",
        policy_kwargs=dict(features_extractor_class=LinearExtractor, share_features_extractor=False),
    )
    critic = {id(p) for group in model.critic_optimizer.param_groups for p in group["params"]}
    names = {name for name, p in model.policy.named_parameters() if id(p) in critic}
    assert names == {
        "vf_features_extractor.linear.weight",
        "vf_features_extractor.linear.bias",
        *(f"mlp_extractor.value_net.{i}.{kind}" for i in (0, 2) for kind in ("weight", "bias")),
        "value_net.weight",
        "value_net.bias",
    }
    assert not any(name.startswith(("vf_", "value_net", "mlp_extractor.value")) for name in model.policy.optimizer.factors)


@pytest.mark.parametrize("saved, loaded", [("joint", "kfac"), ("kfac", "adam"), ("adam", "joint")])
@pytest.mark.fault(
    family="saves",
    fault="loading with another `critic_fit` than the model was saved with",
    outcome="`ValueError` naming both",
)
def test_loading_with_another_critic_fit_says_so(saved, loaded, tmp_path):
    PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, policy_kwargs=SMALL, critic_fit=saved).save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match=f"critic was fitted with critic_fit='{saved}', this model's with '{loaded}'"):
        PPOKFAC.load(tmp_path / "model.zip", critic_fit=loaded)


def test_load_checks_the_critic_settings_it_is_given(tmp_path):
    PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, policy_kwargs=SMALL, critic_fit="adam").save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match="invalid n_critic_epochs=0; allowed: an int >= 1"):
        PPOKFAC.load(tmp_path / "model.zip", n_critic_epochs=0)
    assert PPOKFAC.load(tmp_path / "model.zip", n_critic_epochs=3).n_critic_epochs == 3


def test_a_batch_norm_extractor_is_split_without_touching_its_statistics():
    class NormExtractor(LinearExtractor):
        def __init__(self, observation_space: gym.Space) -> None:
            super().__init__(observation_space)
            self.norm = nn.BatchNorm1d(4)

        def forward(self, observations: torch.Tensor) -> torch.Tensor:
            return self.norm(self.linear(observations))

    kwargs = dict(features_extractor_class=NormExtractor, share_features_extractor=False)
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, critic_fit="kfac", policy_kwargs=kwargs)
    for extractor in (model.policy.pi_features_extractor, model.policy.vf_features_extractor):
        assert extractor.norm.num_batches_tracked.item() == 0
    model.learn(64)


class KFACCriticACKTR(ACKTR):
    """ACKTR whose "auto" fits a critic of its own by K-FAC, as ACKTR's did before 0.8.0."""

    auto_critic_fit = "kfac"


@pytest.mark.parametrize("algo, fit", [(PPOKFAC, "adam"), (ACKTR, "adam"), (KFACCriticACKTR, "kfac")])
def test_auto_fits_a_critic_of_its_own_apart_and_a_shared_one_jointly(algo, fit):
    """PPOKFAC's and ACKTR's critic of its own by Adam (5 epochs of 512 at 3e-3), the ablation's choices; by K-FAC
    (5 whole-batch steps at 0.1) for an algorithm whose ``auto_critic_fit`` says so."""
    separate = algo("MlpPolicy", "Pendulum-v1", n_steps=64)
    value_layers = [
        m for m in (*separate.policy.mlp_extractor.value_net, separate.policy.value_net) if isinstance(m, nn.Linear)
    ]
    assert separate.critic_fit == fit
    if fit == "kfac":
        assert isinstance(separate.critic_optimizer, KFACOptimizer)
        critic_modules = {id(h.module) for h in separate.critic_optimizer.registration.module_helpers}
        assert critic_modules == {id(m) for m in value_layers}
        assert (separate.critic_learning_rate, separate.n_critic_epochs, separate.critic_batch_size) == (0.1, 5, None)
    else:
        assert isinstance(separate.critic_optimizer, torch.optim.Adam)
        critic_params = {id(p) for group in separate.critic_optimizer.param_groups for p in group["params"]}
        assert critic_params == {id(p) for m in value_layers for p in m.parameters()}
        assert (separate.critic_learning_rate, separate.n_critic_epochs, separate.critic_batch_size) == (3e-3, 5, 512)
    # a features extractor with parameters, shared by both heads (SB3's default for CnnPolicy): one joint optimizer
    shared = algo("MlpPolicy", "Pendulum-v1", n_steps=64, policy_kwargs=dict(features_extractor_class=LinearExtractor))
    assert shared.critic_fit == "joint" and shared.critic_optimizer is None
    assert id(shared.policy.value_net) in {id(h.module) for h in shared.policy.optimizer.registration.module_helpers}
    shared.learn(64)


@pytest.mark.fault(
    family="settings",
    fault="critic settings with `critic_fit='auto'` for a policy whose heads share parameters",
    outcome="`ValueError` naming the settings that would not be used, the shared parameters and the two ways out",
)
@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR, KFACCriticACKTR])
def test_auto_with_a_shared_critic_refuses_critic_settings_it_would_not_use(algo):
    kwargs = dict(n_steps=64, policy_kwargs=dict(features_extractor_class=LinearExtractor))
    with pytest.raises(ValueError, match=r"n_critic_epochs would not be used; pass policy_kwargs="):
        algo("MlpPolicy", "Pendulum-v1", n_critic_epochs=3, **kwargs)
    if algo.auto_critic_fit == "adam":  # "auto" takes no K-FAC settings for a critic that Adam would fit
        with pytest.raises(ValueError, match=r"critic_kfac_kwargs.*critic_fit='kfac'"):
            algo("MlpPolicy", "Pendulum-v1", critic_kfac_kwargs=dict(damping=0.1), **kwargs)
    else:  # its "auto" fits a critic of its own by K-FAC, so it takes K-FAC settings for it
        with pytest.raises(ValueError, match=r"n_critic_epochs, critic_kfac_kwargs would not be used; pass policy_kwargs="):
            algo("MlpPolicy", "Pendulum-v1", n_critic_epochs=3, critic_kfac_kwargs=dict(damping=0.3), **kwargs)
        algo("MlpPolicy", "Pendulum-v1", critic_kfac_kwargs=dict(damping=0.1), **kwargs)  # the defaults: nothing lost


def test_report_settings_are_sb3_kfac_0_2_0_s_defaults():
    settings = report_settings()
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, **settings)
    assert model.critic_fit == "joint" and model.critic_optimizer is None
    assert model.adaptive_lr_kwargs == {"delta": 0.002}
    assert model.policy.optimizer.free_curvature == "exact"
    assert model.kfac_kwargs["free_damping"] is model.policy.optimizer.param_groups[0]["free_damping"] is None
    assert model.kfac_kwargs["kl_clip"] == model.policy.optimizer.param_groups[0]["kl_clip"] == 0.01  # 0.2.0's
    assert model.gae_lambda == model.rollout_buffer.gae_lambda == 0.95  # 0.2.0's; PPOKFAC's default since 0.8.0: 0.97
    assert PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64).rollout_buffer.gae_lambda == 0.97
    settings["critic_fit"] = "adam"
    assert report_settings()["critic_fit"] == "joint"  # a new dict each time


@pytest.mark.fault(
    family="saves",
    fault=(
        "a model saved by sb3_kfac 0.2.0 (no critic settings in its zip, 7 `kfac_kwargs`, no δ), loaded after the "
        "defaults changed, with and without settings given to `load`"
    ),
    outcome="it loads with its joint critic and 0.2.0's settings, parameters and K-FAC state as saved, and trains on",
)
@pytest.mark.parametrize("given", [{}, dict(kfac_kwargs=dict(damping=0.02))])
def test_a_zip_of_sb3_kfac_0_2_0_loads_with_its_joint_critic_and_settings(given, tmp_path):
    import json
    import zipfile

    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **report_settings())
    model.learn(64)
    model.save(tmp_path / "new.zip")
    kept = ("momentum", "stat_decay", "damping", "kl_clip", "weight_decay", "inv_update_freq", "max_dense_dim")
    with zipfile.ZipFile(tmp_path / "new.zip") as source, zipfile.ZipFile(tmp_path / "old.zip", "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":  # what 0.2.0 wrote
                data = json.loads(content)
                for key in (
                    "critic_fit",
                    "critic_learning_rate",
                    "n_critic_epochs",
                    "critic_batch_size",
                    "critic_kfac_kwargs",
                ):
                    data.pop(key)
                data["kfac_kwargs"] = {key: data["kfac_kwargs"][key] for key in kept}
                data["adaptive_lr_kwargs"] = {}
                content = json.dumps(data).encode()
            target.writestr(item, content)
    with open(tmp_path / "old.zip", "rb") as file:
        for source in (tmp_path / "old.zip", file):
            loaded = PPOKFAC.load(source, env=model.get_env(), **given)
            assert loaded.critic_fit == "joint" and loaded.critic_optimizer is None
            assert loaded.kfac_kwargs["free_curvature"] == loaded.policy.optimizer.free_curvature == "exact"
            assert loaded.kfac_kwargs["dampening"] == 0.0 and loaded.adaptive_lr_kwargs == {"delta": 0.002}
            assert loaded.policy.optimizer.param_groups[0]["damping"] == given.get("kfac_kwargs", {}).get("damping", 1e-2)
            for a, b in zip(model.policy.parameters(), loaded.policy.parameters()):
                assert torch.equal(a, b)
            saved, restored = model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict()
            assert_same_tensors(saved["kfac"], restored["kfac"])  # factors, eigenbases, counters
            assert_same_tensors(saved["state"], restored["state"])  # momentum
    loaded.learn(64, reset_num_timesteps=False)
    # a model of the current defaults told to take its parameters says what to do
    with pytest.raises(ValueError, match=r"critic_fit='joint'.*\*\*report_settings\(\)"):
        PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64).set_parameters(tmp_path / "old.zip")


@pytest.mark.fault(
    family="settings",
    fault="`vf_coef` or `vf_fisher_coef` set while the critic is fitted apart",
    outcome="a warning naming them and why they are not used; the defaults warn about nothing",
)
@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
def test_joint_only_critic_weights_with_a_critic_fitted_apart_are_told(algo, recwarn):
    algo("MlpPolicy", "Pendulum-v1", n_steps=64)
    algo("MlpPolicy", "Pendulum-v1", n_steps=64, vf_coef=2.0, critic_fit="joint")
    assert not recwarn.list
    with pytest.warns(UserWarning, match=r"vf_coef=2.0, vf_fisher_coef=0.5 is not used: the critic is fitted apart") as record:
        algo("MlpPolicy", "Pendulum-v1", n_steps=64, vf_coef=2.0, vf_fisher_coef=0.5)
    assert record[0].filename == __file__  # pointed at the caller, not at SB3's constructor
