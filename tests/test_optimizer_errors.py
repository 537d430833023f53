"""Bad input gets a clear error; numerical failures never touch the parameters and are counted."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer
from tests.oracles import damped_kron_solve, trust_scale


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(lr=-1.0), "lr"),
        (dict(damping=-1e-3), "damping"),
        (dict(stat_decay=1.0), "stat_decay"),
        (dict(stat_decay=-0.1), "stat_decay"),
        (dict(inv_update_freq=0), "inv_update_freq"),
        (dict(inv_update_freq=2.5), "inv_update_freq"),
        (dict(kl_clip=0.0), "kl_clip"),
        (dict(momentum=1.0), "momentum"),
        (dict(weight_decay=-1.0), "weight_decay"),
        (dict(max_dense_dim=0), "max_dense_dim"),
        (dict(lr=float("inf")), "lr"),
        (dict(lr=float("nan")), "lr"),
        (dict(damping=float("inf")), "damping"),
        (dict(kl_clip=float("inf")), "kl_clip"),
        (dict(weight_decay=float("inf")), "weight_decay"),
    ],
)
@pytest.mark.fault(
    family="settings",
    fault=(
        "`KFACOptimizer` settings out of range or not finite (`lr`, `damping`, `stat_decay`, `momentum`, "
        "`kl_clip`, `weight_decay`, `inv_update_freq`, `max_dense_dim`)"
    ),
    outcome="`ValueError` naming the parameter and its range",
)
def test_invalid_hyperparameters_name_the_parameter_and_range(kwargs, name):
    with pytest.raises(ValueError, match=rf"invalid {name}=.*allowed"):
        KFACOptimizer(nn.Linear(2, 2), **kwargs)


def test_models_without_trainable_parameters_and_non_modules_are_rejected():
    with pytest.raises(ValueError, match="no trainable parameters"):
        KFACOptimizer(nn.ReLU())
    frozen = nn.Linear(2, 2).requires_grad_(False)
    with pytest.raises(ValueError, match="no trainable parameters"):
        KFACOptimizer(frozen)
    with pytest.raises(TypeError, match="nn.Module"):
        KFACOptimizer(list(nn.Linear(2, 2).parameters()))  # type: ignore[arg-type]


def test_a_second_parameter_group_is_refused_rather_than_never_stepped():
    model = nn.Sequential(nn.Linear(3, 2), nn.Linear(2, 1))
    opt = KFACOptimizer(model, params=model[0].parameters())
    with pytest.raises(ValueError, match="invalid add_param_group.*allowed: the constructor's `params`"):
        opt.add_param_group({"params": list(model[1].parameters())})
    assert len(opt.param_groups) == 1


def test_step_without_recorded_curvature_is_a_clear_error():
    model = nn.Linear(3, 2)
    opt = KFACOptimizer(model)
    model(torch.randn(4, 3)).sum().backward()
    with pytest.raises(RuntimeError, match="no curvature recorded for 'Linear'.*record_curvature"):
        opt.step()


def test_nested_recording_is_an_error():
    opt = KFACOptimizer(nn.Linear(3, 2))
    with opt.record_curvature(), pytest.raises(RuntimeError, match="nested"), opt.record_curvature():
        pass


def recorded(seed: int = 0) -> tuple[nn.Sequential, KFACOptimizer, torch.Tensor]:
    torch.manual_seed(seed)
    model = nn.Sequential(nn.Linear(3, 4), nn.Tanh(), nn.Linear(4, 2))
    opt = KFACOptimizer(model, inv_update_freq=1)
    x = torch.randn(16, 3)
    with opt.record_curvature():
        model(x).pow(2).sum(1).mean().backward()
    return model, opt, x


def snapshot(model: nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in model.parameters()]


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
@pytest.mark.fault(
    family="numerical",
    fault="a NaN or inf gradient",
    outcome="the step is skipped: no parameter and no momentum buffer touched; counted and logged",
)
def test_non_finite_gradient_skips_the_step(bad):
    model, opt, x = recorded()
    opt.zero_grad()
    model(x).sum().backward()
    opt.step()  # a good step first, so that momentum buffers exist
    buffers = [opt.state[p]["momentum_buffer"].clone() for p in model.parameters()]
    before = snapshot(model)
    opt.zero_grad()
    model(x).sum().backward()
    model[0].weight.grad[0, 0] = bad
    opt.step()
    assert opt.skipped_steps == 1 and opt.steps == 1
    for p, q in zip(model.parameters(), before):
        assert torch.equal(p.detach(), q)
    for p, buf in zip(model.parameters(), buffers):
        assert torch.equal(opt.state[p]["momentum_buffer"], buf)


@pytest.mark.fault(
    family="numerical",
    fault="non-finite curvature statistics",
    outcome="rejected: the factors stay as they were; counted and logged",
)
def test_non_finite_statistics_are_rejected_and_leave_the_factors():
    model, opt, x = recorded()
    before = {name: (a.value.clone(), g.value.clone()) for name, (a, g) in opt.factors.items()}
    with opt.record_curvature():
        (model(x).sum() * float("nan")).backward()
    assert opt.rejected_statistics == 2  # one per layer
    for name, (a, g) in opt.factors.items():
        assert torch.equal(a.value, before[name][0]) and torch.equal(g.value, before[name][1])


def step_with_failing_eigh(monkeypatch, model, opt, x) -> list[torch.Tensor]:
    """One step while torch.linalg.eigh raises; returns the parameters from before it."""

    def failing_eigh(*args, **kwargs):
        raise torch.linalg.LinAlgError("simulated non-convergence")

    monkeypatch.setattr(torch.linalg, "eigh", failing_eigh)
    before = snapshot(model)
    opt.zero_grad()
    model(x).sum().backward()
    opt.step()
    return before


@pytest.mark.fault(
    family="numerical",
    fault="`torch.linalg.eigh` fails",
    outcome="the last good eigendecomposition is kept; counted and logged",
)
def test_failed_eigendecomposition_keeps_the_last_good_one(monkeypatch):
    model, opt, x = recorded()
    decomposed = [(a.value.double(), g.value.double()) for a, g in opt.factors.values()]  # what the first step decomposes
    opt.zero_grad()
    model(x).sum().backward()
    opt.step()
    kept = {name: [t.clone() for t in (a.eigvecs, a.eigvals, g.eigvecs, g.eigvals)] for name, (a, g) in opt.factors.items()}
    with opt.record_curvature():
        model(torch.randn(16, 3)).pow(2).sum(1).mean().backward()
    layers = [model[0], model[2]]
    buffers = [
        torch.cat([opt.state[m.weight]["momentum_buffer"], opt.state[m.bias]["momentum_buffer"][:, None]], 1) for m in layers
    ]

    before = step_with_failing_eigh(monkeypatch, model, opt, x)
    assert opt.eigh_failures == 4 and opt.steps == 2  # A and G of both layers
    for name, (a, g) in opt.factors.items():
        for old, now in zip(kept[name], (a.eigvecs, a.eigvals, g.eigvecs, g.eigvals)):
            assert torch.equal(old, now)
    # the step is the one of the factors last decomposed: a dense solve with them, trust region and momentum as usual
    group = opt.param_groups[0]
    lr, momentum, damping, kl_clip = group["lr"], group["momentum"], group["damping"], group["kl_clip"]
    grads = [torch.cat([m.weight.grad, m.bias.grad[:, None]], 1).double() for m in layers]
    directions = [damped_kron_solve(a, g, grad, damping) for (a, g), grad in zip(decomposed, grads)]
    nu = trust_scale(directions, grads, lr, kl_clip)
    starts = [torch.cat([before[2 * i], before[2 * i + 1][:, None]], 1).double() for i in range(2)]
    for layer, start, buffer, direction in zip(layers, starts, buffers, directions):
        expected = start - lr * (momentum * buffer.double() + nu * direction)
        got = torch.cat([layer.weight, layer.bias[:, None]], 1).detach().double()
        torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-6)


@pytest.mark.fault(
    family="numerical",
    fault="`torch.linalg.eigh` fails before any decomposition succeeded",
    outcome="the step is skipped",
)
def test_failed_first_eigendecomposition_skips_the_step(monkeypatch):
    model, opt, x = recorded()
    before = step_with_failing_eigh(monkeypatch, model, opt, x)
    assert opt.skipped_steps == 1 and opt.eigh_failures >= 1
    for p, q in zip(model.parameters(), before):
        assert torch.equal(p.detach(), q)


@pytest.mark.fault(
    family="numerical",
    fault="the first curvature recording is not finite",
    outcome="the step is skipped with that reason; steps resume with the first finite recording",
)
def test_a_first_recording_that_is_not_finite_skips_the_step_instead_of_failing():
    model = nn.Linear(3, 2)
    opt = KFACOptimizer(model)
    x = torch.full((4, 3), 1e30)  # A = mean x xᵀ overflows
    with opt.record_curvature():
        model(x).pow(2).mean().backward()
    assert opt.rejected_statistics == 1
    before = [p.detach().clone() for p in model.parameters()]
    opt.zero_grad()
    model(torch.randn(4, 3)).sum().backward()
    opt.step()
    assert opt.skipped_steps == 1 and "no finite curvature recorded yet for 'Linear'" in opt.last_skip_reason
    assert all(torch.equal(a, p) for a, p in zip(before, model.parameters()))
    # a finite recording later: steps resume
    with opt.record_curvature():
        model(torch.randn(4, 3)).pow(2).mean().backward()
    opt.zero_grad()
    model(torch.randn(4, 3)).sum().backward()
    opt.step()
    assert opt.steps == 1
