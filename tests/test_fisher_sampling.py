"""The Fisher loss samples actions from the current policy at every step, never uses the rollout's."""

import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

from sb3_kfac import ACKTR, PPOKFAC


class ShiftPolicyMean(BaseCallback):
    """After the rollout, move the policy's mean by 5: the rollout's actions are then far from the policy."""

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        with torch.no_grad():
            self.model.policy.action_net.bias += 5.0


@pytest.mark.parametrize("algo, n_epochs", [(ACKTR, 1), (PPOKFAC, 1), (PPOKFAC, 3)])
def test_fisher_of_the_current_policy(algo, n_epochs):
    """With stat_decay 0 the factors are the last step's statistics. For the Gaussian policy's mean output,
    per-sample gradients of −log π(ã | s) are (μ − ã)/σ², whose second moment is 1/σ² when ã ~ N(μ, σ²), but
    (25 + σ²)/σ⁴ for actions 5 away from μ. For the critic, ∂/∂v of c·(v − (v + ε))² is −2cε: G = 4c²."""
    vf_fisher_coef = 0.5
    kwargs = dict(n_epochs=n_epochs) if algo is PPOKFAC else {}
    model = algo(
        "MlpPolicy",
        "Pendulum-v1",
        n_steps=2048,
        seed=0,
        vf_fisher_coef=vf_fisher_coef,
        critic_fit="joint",  # the critic's term in the actor's Fisher
        kfac_kwargs=dict(stat_decay=0.0),
        **kwargs,
    )
    log_std_seen = []
    real_step = model.policy.optimizer.step

    def step(*args, **kw):  # the Fisher of the step's policy: σ before the step
        log_std_seen.append(model.policy.log_std.detach().clone())
        return real_step(*args, **kw)

    model.policy.optimizer.step = step
    model.learn(2048, callback=ShiftPolicyMean())

    assert len(log_std_seen) == n_epochs
    sigma2 = torch.exp(2 * log_std_seen[-1]).item()
    g_mean = model.policy.optimizer.factors["action_net"][1].value.item()
    g_value = model.policy.optimizer.factors["value_net"][1].value.item()
    # 2048 samples: the second moment's relative standard error is sqrt(2/2048) ≈ 3%
    assert g_mean == pytest.approx(1 / sigma2, rel=0.15)
    assert g_value == pytest.approx(4 * vf_fisher_coef**2, rel=0.15)


class ShiftPolicyLogits(BaseCallback):
    """After the rollout, favour action 0 by 3 logits: the rollout's actions are then stale for the policy."""

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        with torch.no_grad():
            self.model.policy.action_net.bias[0] += 3.0


@pytest.mark.parametrize("algo", [ACKTR, PPOKFAC])
def test_categorical_fisher_of_the_current_policy(algo):
    """With stat_decay 0, the categorical head's G is the last step's second moment of ∂(−log p(ã|s))/∂logits = p − e_ã
    with ã ~ p: its expectation is the mean over the states of diag(p) − ppᵀ (CartPole's 2 actions: [[v, −v], [−v, v]]
    with v the mean of p₀p₁). The rollout's actions, drawn before the logits moved, would give far more."""
    kwargs = dict(n_epochs=1) if algo is PPOKFAC else {}
    model = algo("MlpPolicy", "CartPole-v1", n_steps=2048, seed=0, kfac_kwargs=dict(stat_decay=0.0), **kwargs)
    probabilities = []
    real_step = model.policy.optimizer.step

    def step(*args, **kw):  # the Fisher of the step's policy: p before the step
        obs = torch.as_tensor(model.rollout_buffer.observations.reshape(2048, -1)).float()
        with torch.no_grad():
            probabilities.append(torch.softmax(model.policy.action_net(model.policy.mlp_extractor.forward_actor(obs)), -1))
        return real_step(*args, **kw)

    model.policy.optimizer.step = step
    model.learn(2048, callback=ShiftPolicyLogits())

    (p,) = probabilities
    expected = (torch.diag_embed(p) - p[:, :, None] * p[:, None, :]).mean(0)
    g = model.policy.optimizer.factors["action_net"][1].value
    v = expected[0, 0].item()
    assert 0.01 < v < 0.2  # skewed by the shift, not uniform (0.25)
    # 2048 samples of a Bernoulli-like second moment: a relative standard error of a few percent
    torch.testing.assert_close(g.double(), expected.double(), rtol=0.15, atol=0.0)
