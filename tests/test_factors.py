"""The factors agree with curvlinops' KFAC, and A ⊗ G is the exact Fisher where the model makes K-FAC exact."""

from __future__ import annotations

import pytest
import torch
from curvlinops import KFACLinearOperator
from torch import nn

from sb3_kfac import KFACOptimizer

pytestmark = pytest.mark.usefixtures("float64")


def make_model(kind: str) -> nn.Sequential:
    if kind == "conv":
        return nn.Sequential(
            nn.Conv2d(2, 3, kernel_size=3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(3, 4, kernel_size=2, dilation=2),
            nn.Flatten(),
            nn.Linear(4, 5),
        )
    return nn.Sequential(nn.Linear(6, 8), nn.Tanh(), nn.Linear(8, 8), nn.Tanh(), nn.Linear(8, 5))


def curvlinops_factors(model, x, y, fisher_type):
    params = [p for p in model.parameters()]
    kfac = KFACLinearOperator(
        model,
        nn.CrossEntropyLoss(),
        params,
        [(x, y)],
        fisher_type=fisher_type,
        separate_weight_and_bias=False,  # bias as homogeneous coordinate, like ours
        check_deterministic=False,
    )
    kfac.compute_kronecker_factors()
    return kfac._input_covariances, kfac._gradient_covariances


def sample_inputs(kind: str, batch: int) -> torch.Tensor:
    return torch.randn(batch, 2, 6, 6) if kind == "conv" else torch.randn(batch, 6)


@pytest.mark.parametrize("kind", ["mlp", "conv"])
def test_empirical_fisher_factors_match_curvlinops(kind):
    torch.manual_seed(0)
    model = make_model(kind)
    x, y = sample_inputs(kind, 12), torch.randint(0, 5, (12,))
    ref_a, ref_g = curvlinops_factors(model, x, y, "empirical")
    opt = KFACOptimizer(model)
    with opt.record_curvature():
        nn.functional.cross_entropy(model(x), y).backward()
    for name, (a, g) in opt.factors.items():
        torch.testing.assert_close(a.value, ref_a[name])
        torch.testing.assert_close(g.value, ref_g[name])


@pytest.mark.parametrize("kind", ["mlp", "conv"])
def test_true_fisher_factors_match_curvlinops(kind):
    """The type-2 (exact expectation over labels) Fisher: each input is repeated once per class c with its
    per-sample loss weighted by √(C·p_c), so that the mean of gradient outer products is Σ_c p_c ∇_c ∇_cᵀ."""
    torch.manual_seed(1)
    model = make_model(kind)
    batch, classes = 10, 5
    x = sample_inputs(kind, batch)
    ref_a, ref_g = curvlinops_factors(model, x, torch.randint(0, classes, (batch,)), "type-2")
    opt = KFACOptimizer(model)
    repeated = x.repeat_interleave(classes, dim=0)
    labels = torch.arange(classes).repeat(batch)
    with opt.record_curvature():
        logits = model(repeated)
        probs = logits.softmax(dim=1).gather(1, labels[:, None])[:, 0].detach()
        weights = (classes * probs).sqrt()
        (weights * nn.functional.cross_entropy(logits, labels, reduction="none")).mean().backward()
    for name, (a, g) in opt.factors.items():
        torch.testing.assert_close(a.value, ref_a[name])
        torch.testing.assert_close(g.value, ref_g[name])


def exact_fisher(model: nn.Module, x: torch.Tensor, output_fisher) -> torch.Tensor:
    """F = mean_i J_iᵀ F_out(x_i) J_i with J_i the Jacobian of the outputs w.r.t. [W b] (column-stacked)."""
    layer = model[0] if isinstance(model, nn.Sequential) else model
    params = {"weight": layer.weight.detach(), "bias": layer.bias.detach()}

    def out_fn(weight, bias, xi):
        return torch.func.functional_call(layer, {"weight": weight, "bias": bias}, (xi,))

    jac_w, jac_b = torch.func.vmap(torch.func.jacrev(out_fn, argnums=(0, 1)), in_dims=(None, None, 0))(
        params["weight"], params["bias"], x
    )
    # column-stacked vec of W̄ = [W b]: columns of W first, then b
    jac = torch.cat([jac_w.transpose(2, 3).reshape(x.shape[0], jac_w.shape[1], -1), jac_b], dim=2)
    outputs = model(x).detach()
    return torch.stack([jac[i].T @ output_fisher(outputs[i]) @ jac[i] for i in range(x.shape[0])]).mean(0)


def test_gaussian_linear_model_kfac_is_exact_fisher():
    """For s = W x + b with a fixed-variance Gaussian, F = E[ā āᵀ] ⊗ σ⁻²I exactly. Sampling ã = μ ± σ√d e_k
    for every k (an exact quadrature of the Gaussian's second moment) makes G exact too."""
    torch.manual_seed(2)
    in_dim, out_dim, sigma, batch = 4, 3, 0.7, 20
    layer = nn.Linear(in_dim, out_dim)
    x = torch.randn(batch, in_dim)
    opt = KFACOptimizer(layer)
    offsets = torch.cat([torch.eye(out_dim), -torch.eye(out_dim)]) * sigma * out_dim**0.5  # (2d, d)
    with opt.record_curvature():
        mean = layer(x.repeat_interleave(2 * out_dim, dim=0))
        actions = mean.detach() + offsets.repeat(batch, 1)
        nll = 0.5 * (((actions - mean) / sigma) ** 2).sum(dim=1)
        nll.mean().backward()
    ((a, g),) = opt.factors.values()
    reference = exact_fisher(layer, x, lambda out: torch.eye(out_dim) / sigma**2)
    torch.testing.assert_close(torch.kron(a.value, g.value), reference)


def test_softmax_single_input_kfac_is_exact_fisher():
    """For one input through one linear layer with a softmax, F = ā āᵀ ⊗ (diag p − p pᵀ): K-FAC is exact."""
    torch.manual_seed(3)
    classes = 4
    layer = nn.Linear(3, classes)
    x = torch.randn(1, 3)
    opt = KFACOptimizer(layer)
    with opt.record_curvature():
        logits = layer(x.repeat(classes, 1))
        labels = torch.arange(classes)
        probs = logits.softmax(1).gather(1, labels[:, None])[:, 0].detach()
        ((classes * probs).sqrt() * nn.functional.cross_entropy(logits, labels, reduction="none")).mean().backward()
    ((a, g),) = opt.factors.values()

    def softmax_fisher(logits):
        p = logits.softmax(0)
        return torch.diag(p) - torch.outer(p, p)

    torch.testing.assert_close(torch.kron(a.value, g.value), exact_fisher(layer, x, softmax_fisher))
