"""Each K-FAC step preconditions the gradient of its algorithm's loss: PPO's clipped surrogate (PPOKFAC) and A2C's
loss (ACKTR), written out here from SB3's public ``evaluate_actions`` as SB3's PPO and A2C define them."""

from __future__ import annotations

import copy
from typing import Any

import pytest
import torch
import torch.nn.functional as F

from sb3_kfac import ACKTR, PPOKFAC
from sb3_kfac.common import kfac_update

ENT_COEF = 0.01
VF_COEF = 0.5


def _captured_steps(
    model: Any, monkeypatch: pytest.MonkeyPatch, timesteps: int, every_step_steps: bool = True
) -> list[dict[str, Any]]:
    """Train ``model`` and return, for every K-FAC step, its batch, the parameters before it and the gradient that
    ``step()`` received (``every_step_steps=False``: a step may be stopped before ``step()``, and has no gradient)."""
    steps: list[dict[str, Any]] = []
    step = kfac_update.kfac_step

    def recording(policy: Any, optimizer: Any, batch: Any, *args: Any, **kwargs: Any) -> Any:
        steps.append({"batch": batch, "before": copy.deepcopy(policy.state_dict())})
        return step(policy, optimizer, batch, *args, **kwargs)

    def gradient(optimizer: Any, args: Any, kwargs: Any) -> None:
        steps[-1]["grads"] = [None if p.grad is None else p.grad.clone() for p in model.policy.parameters()]

    monkeypatch.setattr(kfac_update, "kfac_step", recording)
    model.policy.optimizer.register_step_pre_hook(gradient)
    model.learn(timesteps)
    assert steps and (all("grads" in s for s in steps) or not every_step_steps)
    return steps


def _evaluated(model: Any, state: dict[str, Any], batch: Any) -> tuple[Any, torch.Tensor, torch.Tensor, torch.Tensor]:
    """A copy of the policy with the parameters of ``state``, and its values, log-probabilities and entropy on
    ``batch`` (SB3's public API)."""
    policy = copy.deepcopy(model.policy)
    policy.load_state_dict(state)
    policy.set_training_mode(True)
    actions = batch.actions.long().flatten() if model.action_space.__class__.__name__ == "Discrete" else batch.actions
    values, log_prob, entropy = policy.evaluate_actions(batch.observations, actions)
    return policy, values.flatten(), log_prob, entropy


def _normalized(advantages: torch.Tensor) -> torch.Tensor:
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)


def _assert_gradient(policy: Any, loss: torch.Tensor, captured: list[torch.Tensor | None]) -> None:
    expected = torch.autograd.grad(loss, list(policy.parameters()), allow_unused=True)
    for (name, _), want, got in zip(policy.named_parameters(), expected, captured):
        if want is None:
            assert got is None or not got.any(), name
            continue
        assert got is not None, name
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-7, msg=lambda m, name=name: f"{name}: {m}")


@pytest.mark.parametrize("env_id", ["Reacher-v5", "CartPole-v1"])
def test_ppokfac_steps_on_the_gradient_of_ppo_s_clipped_surrogate_with_entropy_and_clipped_values(env_id, monkeypatch):
    clip_range, clip_range_vf = 0.05, 0.1  # narrow: the later steps of each update clip the ratio and the values
    model = PPOKFAC(
        "MlpPolicy",
        env_id,
        n_steps=256,
        batch_size=64,
        n_epochs=3,
        critic_fit="joint",
        vf_coef=VF_COEF,
        ent_coef=ENT_COEF,
        clip_range=clip_range,
        clip_range_vf=clip_range_vf,
        seed=0,
    )
    steps = _captured_steps(model, monkeypatch, 2 * 256)
    assert len(steps) == 2 * 3 * 4
    clipped, values_clipped = 0.0, 0.0
    for s in steps:
        batch = s["batch"]
        policy, values, log_prob, entropy = _evaluated(model, s["before"], batch)
        advantages = _normalized(batch.advantages)
        ratio = torch.exp(log_prob - batch.old_log_prob)
        surrogate = torch.min(advantages * ratio, advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range))
        kept = batch.old_values + torch.clamp(values - batch.old_values, -clip_range_vf, clip_range_vf)
        loss = -surrogate.mean() - ENT_COEF * entropy.mean() + VF_COEF * F.mse_loss(batch.returns, kept)
        _assert_gradient(policy, loss, s["grads"])
        clipped = max(clipped, ((ratio - 1).abs() > clip_range).float().mean().item())
        values_clipped = max(values_clipped, ((values - batch.old_values).abs() > clip_range_vf).float().mean().item())
    # the test covers the clipped branches
    assert clipped > 0.05 and values_clipped > 0.05


@pytest.mark.parametrize("env_id", ["Reacher-v5", "CartPole-v1"])
def test_acktr_steps_on_the_gradient_of_a2c_s_loss_with_entropy(env_id, monkeypatch):
    model = ACKTR("MlpPolicy", env_id, n_steps=256, critic_fit="joint", vf_coef=VF_COEF, ent_coef=ENT_COEF, seed=0)
    steps = _captured_steps(model, monkeypatch, 3 * 256)
    assert len(steps) == 3
    for s in steps:
        batch = s["batch"]
        policy, values, log_prob, entropy = _evaluated(model, s["before"], batch)
        advantages = _normalized(batch.advantages)
        loss = -(advantages * log_prob).mean() - ENT_COEF * entropy.mean() + VF_COEF * F.mse_loss(batch.returns, values)
        _assert_gradient(policy, loss, s["grads"])


@pytest.mark.parametrize("target_kl", [None, 1e-6])
def test_the_logged_approx_kl_is_the_last_epoch_s_with_the_step_that_stopped_it_as_sb3_logs_it(target_kl, monkeypatch):
    # whole-batch epochs: the first step's ratio is 1 (approx_kl 0); a tiny target_kl stops the update at the second
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=256, n_epochs=3, target_kl=target_kl, seed=0)
    steps = _captured_steps(model, monkeypatch, 256, every_step_steps=False)
    assert len(steps) == (2 if target_kl else 3)
    by_hand = []
    for s in steps:
        _, _, log_prob, _ = _evaluated(model, s["before"], s["batch"])
        log_ratio = (log_prob - s["batch"].old_log_prob).detach()
        by_hand.append(torch.mean(torch.exp(log_ratio) - 1 - log_ratio).item())
    assert by_hand[0] == pytest.approx(0.0, abs=1e-7) and by_hand[-1] > 1e-6
    assert model.logger.name_to_value["train/approx_kl"] == pytest.approx(by_hand[-1], rel=1e-4)
