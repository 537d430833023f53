"""Free parameters (log_std and anything outside Linear/Conv2d) get exact per-sample Fisher blocks."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer
from tests.oracles import damped_kron_solve, homogeneous, kfac_factors, trust_scale

pytestmark = pytest.mark.usefixtures("float64")


class GaussianPolicy(nn.Module):
    """A linear Gaussian policy with a state-independent log_std, like SB3's DiagGaussian head."""

    def __init__(self, obs_dim: int = 4, act_dim: int = 3) -> None:
        super().__init__()
        self.mean = nn.Linear(obs_dim, act_dim)
        self.log_std = nn.Parameter(torch.randn(act_dim) * 0.3)

    def nll(self, obs: torch.Tensor, actions: torch.Tensor, log_std: torch.Tensor | None = None) -> torch.Tensor:
        mean = self.mean(obs)
        log_std = self.log_std if log_std is None else log_std
        return (0.5 * ((actions - mean) / log_std.exp()) ** 2 + log_std).sum(dim=1)

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return self.mean(obs) + torch.randn(obs.shape[0], self.log_std.shape[0]) * self.log_std.exp()


def per_sample_grads_by_loop(loss_fn, param: nn.Parameter, batch: int) -> torch.Tensor:
    return torch.stack([torch.autograd.grad(loss_fn(i), param)[0] for i in range(batch)])


@pytest.mark.parametrize("way, free_damping", [("per_sample", None), ("backward", None), ("per_sample", 0.3)])
def test_free_block_is_mean_outer_product_of_per_sample_gradients_and_step_is_exact(way, free_damping):
    """With ``free_damping`` the free block is damped by it, the layers' blocks by ``damping`` still."""
    torch.manual_seed(0)
    policy = GaussianPolicy()
    lr, damping, kl_clip = 0.5, 1e-2, 1e-5
    opt = KFACOptimizer(policy, lr=lr, momentum=0.0, damping=damping, kl_clip=kl_clip, free_damping=free_damping)
    obs = torch.randn(32, 4)
    actions = policy.sample(obs)

    # oracle: per-sample gradients one sample at a time
    grads_log_std = per_sample_grads_by_loop(
        lambda i: policy.nll(obs[i : i + 1], actions[i : i + 1]).sum(), policy.log_std, 32
    )
    f_log_std = grads_log_std.T @ grads_log_std / 32
    pre = policy.mean(obs).detach().requires_grad_()
    nll = (0.5 * ((actions - pre) / policy.log_std.detach().exp()) ** 2).sum(dim=1)
    out_grads = torch.autograd.grad(nll.sum(), pre)[0]
    a_ref, g_ref = kfac_factors(homogeneous(obs)[:, None, :], out_grads[:, None, :])

    with opt.record_curvature() as curvature:
        if way == "per_sample":
            policy.nll(obs, actions, curvature.per_sample(policy.log_std, 32)).mean().backward()
        else:
            curvature.backward_per_sample(policy.nll(obs, actions))
    torch.testing.assert_close(opt.factors["log_std"][1].value, f_log_std)
    torch.testing.assert_close(opt.factors["mean"][0].value, a_ref)
    torch.testing.assert_close(opt.factors["mean"][1].value, g_ref)

    opt.zero_grad()
    loss = (policy.mean(obs) ** 2).mean() + (policy.log_std**2).sum()
    loss.backward()
    grad_w = torch.cat([policy.mean.weight.grad, policy.mean.bias.grad[:, None]], dim=1)
    grad_s = policy.log_std.grad[:, None].clone()
    before_w = torch.cat([policy.mean.weight, policy.mean.bias[:, None]], dim=1).detach().clone()
    before_s = policy.log_std.detach().clone()
    v_w = damped_kron_solve(a_ref, g_ref, grad_w, damping)
    v_s = torch.linalg.solve(f_log_std + (damping if free_damping is None else free_damping) * torch.eye(3), grad_s)
    nu = trust_scale([v_w, v_s], [grad_w, grad_s], lr, kl_clip)
    assert nu < 1.0
    opt.step()
    after_w = torch.cat([policy.mean.weight, policy.mean.bias[:, None]], dim=1).detach()
    torch.testing.assert_close(after_w, before_w - lr * nu * v_w)
    torch.testing.assert_close(policy.log_std.detach(), before_s - lr * nu * v_s[:, 0])


def test_add_per_sample_grads_and_diagonal_blocks_for_large_free_parameters():
    torch.manual_seed(1)
    model = nn.Sequential(nn.Linear(3, 5), nn.LayerNorm(5), nn.Linear(5, 2))
    with pytest.warns(UserWarning, match="LayerNorm"):
        opt = KFACOptimizer(model, max_dense_dim=4)  # LayerNorm's 5-element weight and bias go diagonal
    assert {h.name for h in opt.registration.free_helpers} == {"1.weight", "1.bias"}
    x, y = torch.randn(7, 3), torch.randn(7, 2)

    def losses(i=None):
        xs, ys = (x, y) if i is None else (x[i : i + 1], y[i : i + 1])
        return ((model(xs) - ys) ** 2).sum(dim=1)

    reference = per_sample_grads_by_loop(lambda i: losses(i).sum(), model[1].weight, 7)
    with opt.record_curvature() as curvature:
        curvature.backward_per_sample(losses())
    torch.testing.assert_close(opt.factors["1.weight"][1].value, (reference**2).mean(0))

    opt2 = KFACOptimizer(model, max_dense_dim=8)
    with opt2.record_curvature() as curvature:
        losses().mean().backward()
        curvature.add_per_sample_grads({model[1].weight: reference, model[1].bias: torch.zeros(7, 5)})
    torch.testing.assert_close(opt2.factors["1.weight"][1].value, reference.T @ reference / 7)


def test_free_parameter_without_per_sample_curvature_is_a_clear_error():
    policy = GaussianPolicy()
    opt = KFACOptimizer(policy)
    obs = torch.randn(8, 4)
    with opt.record_curvature():
        policy.nll(obs, policy.sample(obs)).mean().backward()  # plain backward: no per-sample gradients
    with pytest.raises(RuntimeError, match=r"log_std.*per-sample gradients: `curvature\.per_sample"):
        opt.step()


def test_recurrent_modules_are_named_in_a_warning():
    with pytest.warns(UserWarning, match="recurrent"):
        KFACOptimizer(nn.GRU(3, 4))
