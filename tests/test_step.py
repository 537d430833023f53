"""The step equals a dense solve of (A ⊗ G + λI)⁻¹ vec(∇W̄) built from explicit activations and gradients."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer
from tests.oracles import conv_patches, damped_kron_solve, homogeneous, kfac_factors, trust_scale

pytestmark = pytest.mark.usefixtures("float64")


def make_mlp(bias: bool = True, inputs: int = 4) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, 6, bias=bias), nn.Tanh(), nn.Linear(6, 3, bias=bias))


def make_conv() -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(2, 3, kernel_size=3, stride=2, padding=1), nn.Flatten(), nn.Tanh(), nn.Linear(27, 3))


def weight_matrix(layer: nn.Module) -> torch.Tensor:
    weight = layer.weight.reshape(layer.weight.shape[0], -1)
    return weight if layer.bias is None else torch.cat([weight, layer.bias[:, None]], dim=1)


def grad_matrix(layer: nn.Module) -> torch.Tensor:
    grad = layer.weight.grad.reshape(layer.weight.shape[0], -1)
    return grad if layer.bias is None else torch.cat([grad, layer.bias.grad[:, None]], dim=1)


def fisher_losses(out: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Per-sample Gaussian negative log-likelihoods of fixed (sampled) targets."""
    return 0.5 * ((out - targets) ** 2).sum(dim=1)


def oracle_rows(model: nn.Sequential, x: torch.Tensor, targets: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(ā rows, per-sample output-gradient rows) for each layer, each of shape (B, positions, dim)."""
    first, last = model[0], model[-1]
    with torch.no_grad():
        w1, w2 = weight_matrix(first), weight_matrix(last)
    has_bias = first.bias is not None
    extend = homogeneous if has_bias else (lambda rows: rows)
    batch = x.shape[0]
    if isinstance(first, nn.Conv2d):
        patches = conv_patches(x, kernel=3, stride=2, padding=1)  # (B, L, C·k·k)
        inputs1 = torch.stack([extend(p) for p in patches])
        pre1 = (inputs1 @ w1.T).detach().requires_grad_()  # (B, L, out channels)
        hidden = torch.tanh(pre1.transpose(1, 2).reshape(batch, -1))  # channel-major flatten, as nn.Flatten
    else:
        inputs1 = extend(x)[:, None, :]
        pre1 = (inputs1 @ w1.T).detach().requires_grad_()
        hidden = torch.tanh(pre1[:, 0, :])
    inputs2 = extend(hidden)[:, None, :]
    out = (inputs2 @ w2.T)[:, 0, :]
    assert torch.allclose(out, model(x)), "the oracle's forward pass must be the model's"
    grad1, grad_out = torch.autograd.grad(fisher_losses(out, targets).sum(), [pre1, out])
    return [(inputs1.detach(), grad1), (inputs2.detach(), grad_out[:, None, :])]


def fold_running_factors(
    running: list[list[torch.Tensor]], rows: list[tuple[torch.Tensor, torch.Tensor]], decay: float
) -> None:
    """The oracle's running averages [A, G] per layer: the first recording sets them, later ones fold in with ``decay``."""
    for i, (inputs, grads) in enumerate(rows):
        a_new, g_new = kfac_factors(inputs, grads)
        if len(running) <= i:
            running.append([a_new, g_new])
        else:
            running[i] = [decay * running[i][0] + (1 - decay) * a_new, decay * running[i][1] + (1 - decay) * g_new]


CASES = [
    # model, kl_clip, inv_update_freq, momentum, weight_decay
    ("mlp", None, 1, 0.0, 0.0),
    ("mlp", 1e-6, 1, 0.0, 0.0),
    ("mlp", 1e-6, 2, 0.5, 1e-2),
    ("mlp_nobias", 1e-5, 1, 0.0, 0.0),
    ("mlp_one_input", 1e-5, 2, 0.5, 0.0),  # Linear(1, 6, bias=False): a 1×1 A factor, recorded like any other
    ("conv", None, 1, 0.0, 0.0),
    ("conv", 1e-6, 2, 0.5, 1e-2),
]


@pytest.mark.parametrize("kind, kl_clip, inv_update_freq, momentum, weight_decay", CASES)
def test_step_equals_dense_kronecker_solve(kind, kl_clip, inv_update_freq, momentum, weight_decay):
    torch.manual_seed(0)
    inputs = 1 if kind == "mlp_one_input" else 4
    model = make_conv() if kind == "conv" else make_mlp(bias=kind not in ("mlp_nobias", "mlp_one_input"), inputs=inputs)
    lr, damping, decay = 0.3, 1e-2, 0.8
    opt = KFACOptimizer(
        model,
        lr=lr,
        momentum=momentum,
        stat_decay=decay,
        damping=damping,
        kl_clip=kl_clip,
        weight_decay=weight_decay,
        inv_update_freq=inv_update_freq,
    )
    layers = [model[0], model[-1]]
    running: list[list[torch.Tensor]] = []  # oracle running averages [A, G] per layer
    frozen: list[list[torch.Tensor]] = []  # the factors at the last eigendecomposition
    buffers: list[torch.Tensor | None] = [None, None]
    scales = []
    for step in range(4):
        x = torch.randn(16, 2, 5, 5) if kind == "conv" else torch.randn(16, inputs)
        targets = torch.randn(16, 3)

        # oracle: factors from explicit rows, running averages, stale eigenbases, dense solve
        fold_running_factors(running, oracle_rows(model, x, targets), decay)
        if step % inv_update_freq == 0:
            frozen = [[a.clone(), g.clone()] for a, g in running]

        # the optimizer
        with opt.record_curvature():
            out = model(x)
            fisher_losses(out, targets).mean().backward(retain_graph=True)
        opt.zero_grad()
        (out**3).mean().backward()  # any loss other than the Fisher loss
        grads = [grad_matrix(layer) + weight_decay * weight_matrix(layer).detach() for layer in layers]
        before = [weight_matrix(layer).detach().clone() for layer in layers]

        directions = [damped_kron_solve(a, g, grad, damping + weight_decay) for (a, g), grad in zip(frozen, grads)]
        nu = trust_scale(directions, grads, lr, kl_clip)
        scales.append(nu)
        expected = []
        for i, direction in enumerate(directions):
            buffers[i] = nu * direction if buffers[i] is None or momentum == 0 else momentum * buffers[i] + nu * direction
            expected.append(before[i] - lr * buffers[i])

        opt.step()
        for i, layer in enumerate(layers):
            torch.testing.assert_close(weight_matrix(layer).detach(), expected[i], rtol=1e-9, atol=1e-11)
        assert opt.last_trust_scale == pytest.approx(nu, rel=1e-9)
        predicted = 0.5 * lr**2 * nu**2 * sum(float((d * g).sum()) for d, g in zip(directions, grads))
        assert opt.last_predicted_kl == pytest.approx(predicted, rel=1e-9)
    if kl_clip is not None:
        assert min(scales) < 1.0, "the test must exercise the trust-region clip"


def test_factors_follow_running_average_of_recordings():
    """First record sets S = S_new; later ones S ← d·S + (1−d)·S_new; a block without backward, or discarded, records
    nothing, nor does a paused part of a block."""
    torch.manual_seed(1)
    model = make_mlp()
    opt = KFACOptimizer(model, stat_decay=0.9)
    xs = [torch.randn(8, 4) for _ in range(3)]
    targets = [torch.randn(8, 3) for _ in range(3)]
    expected = None
    for x, t in zip(xs, targets):
        inputs, grads = oracle_rows(model, x, t)[1]
        a_new, g_new = kfac_factors(inputs, grads)
        expected = (a_new, g_new) if expected is None else (0.9 * expected[0] + 0.1 * a_new, 0.9 * expected[1] + 0.1 * g_new)
        with opt.record_curvature():
            fisher_losses(model(x), t).mean().backward()
        with opt.record_curvature():
            model(torch.randn(8, 4))  # forward only: must not enter the averages
        with opt.record_curvature() as discarded:
            fisher_losses(model(torch.randn(8, 4)), t).mean().backward()
            discarded.discard()  # a step that will not be taken: must not either
        with opt.record_curvature() as curvature:
            fisher_losses(model(x), t).mean().backward()
            with curvature.pause():  # a training loss that runs the model again: must not either
                fisher_losses(model(torch.randn(8, 4)), t).mean().backward()
        expected = (0.9 * expected[0] + 0.1 * a_new, 0.9 * expected[1] + 0.1 * g_new)  # that block's own recording
        model(torch.randn(8, 4)).sum().backward()  # outside any block: must not either
    a, g = opt.factors["2"]
    torch.testing.assert_close(a.value, expected[0])
    torch.testing.assert_close(g.value, expected[1])


def test_recorder_backward_records_like_plain_backward_and_leaves_grad_alone():
    torch.manual_seed(2)
    model = make_conv()
    twin = make_conv()
    twin.load_state_dict(model.state_dict())
    opt, twin_opt = KFACOptimizer(model), KFACOptimizer(twin)
    x, targets = torch.randn(6, 2, 5, 5), torch.randn(6, 3)
    with opt.record_curvature() as curvature:
        curvature.backward(fisher_losses(model(x), targets).mean())
    with twin_opt.record_curvature():
        fisher_losses(twin(x), targets).mean().backward()
    assert all(p.grad is None for p in model.parameters())
    for name, (a, g) in opt.factors.items():
        torch.testing.assert_close(a.value, twin_opt.factors[name][0].value)
        torch.testing.assert_close(g.value, twin_opt.factors[name][1].value)
