"""log_std's Fisher block in SB3 policies equals per-sample gradients taken one sample at a time."""

import pytest
import torch

from sb3_kfac import PPOKFAC
from sb3_kfac.common.fisher import policy_forward


@pytest.mark.parametrize(
    "use_sde, policy_kwargs",
    [
        (False, dict()),
        (True, dict()),
        (True, dict(full_std=False)),
        (True, dict(use_expln=True, squash_output=True)),
    ],
    ids=["gaussian", "gsde", "gsde-reduced-std", "gsde-expln-squashed"],
)
def test_free_parameter_block_is_the_exact_per_sample_fisher(use_sde, policy_kwargs):
    # the exact block named: with free_curvature "auto" or "damping" a Gaussian's log_std is stepped without the block
    kfac_kwargs = dict(free_curvature="exact")
    model = PPOKFAC(
        "MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, use_sde=use_sde, policy_kwargs=policy_kwargs, kfac_kwargs=kfac_kwargs
    )
    policy, opt = model.policy, model.policy.optimizer
    with torch.no_grad():
        policy.log_std.add_(0.3 * torch.randn_like(policy.log_std))  # not all equal
    batch = 16
    obs = torch.randn(batch, 3)
    with torch.no_grad():
        actions = policy.get_distribution(obs).sample().clamp(-0.99, 0.99)  # inside tanh's range when squashed

    # oracle: SB3's own distribution, one sample at a time
    grads = []
    for i in range(batch):
        nll = -policy.get_distribution(obs[i : i + 1]).log_prob(actions[i : i + 1]).sum()
        grads.append(torch.autograd.grad(nll, policy.log_std)[0].flatten())
    grads = torch.stack(grads)
    expected = grads.T @ grads / batch

    opt.stat_decay = 0.0
    with torch.no_grad():
        reference = policy.get_distribution(obs).distribution
    with opt.record_curvature() as curvature:
        distribution, _ = policy_forward(policy, obs, curvature)
        # the same distribution as SB3 builds it
        torch.testing.assert_close(distribution.distribution.mean, reference.mean)
        torch.testing.assert_close(distribution.distribution.stddev, reference.stddev)
        curvature.backward(-distribution.log_prob(actions).mean())
    torch.testing.assert_close(opt.factors["log_std"][1].value, expected, rtol=1e-4, atol=1e-6)
