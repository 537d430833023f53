"""Optimizer options against dense solves: a part of a model, momentum dampening, weight decay only in the
damping, and free parameters preconditioned by the damping alone."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer
from tests.oracles import damped_kron_solve, kfac_factors, trust_scale
from tests.test_step import fisher_losses, fold_running_factors, grad_matrix, make_mlp, oracle_rows, weight_matrix

pytestmark = pytest.mark.usefixtures("float64")


@pytest.mark.parametrize("dampening, weight_decay_mode", [(0.0, "gradient"), (0.5, "gradient"), (0.5, "damping")])
def test_two_optimizers_over_disjoint_parts_each_equal_a_dense_solve_on_their_own_blocks(dampening, weight_decay_mode):
    """Each optimizer records, preconditions and trust-region-scales only its own layer; momentum dampened."""
    torch.manual_seed(0)
    model = make_mlp()
    lr, damping, decay, momentum, weight_decay, kl_clip = 0.3, 1e-2, 0.8, 0.5, 1e-2, 1e-6
    kwargs = dict(
        lr=lr,
        momentum=momentum,
        stat_decay=decay,
        damping=damping,
        kl_clip=kl_clip,
        weight_decay=weight_decay,
        inv_update_freq=1,
        dampening=dampening,
        weight_decay_mode=weight_decay_mode,
    )
    first, last = model[0], model[-1]
    optimizers = [
        KFACOptimizer(model, params=first.parameters(), **kwargs),
        KFACOptimizer(model, params=last.parameters(), **kwargs),
    ]
    assert [list(opt.factors) for opt in optimizers] == [["0"], ["2"]]
    running: list[list[torch.Tensor]] = []
    buffers: list[torch.Tensor | None] = [None, None]
    for _ in range(3):
        x, targets = torch.randn(16, 4), torch.randn(16, 3)
        fold_running_factors(running, oracle_rows(model, x, targets), decay)
        for opt in optimizers:  # each records only its own layer
            with opt.record_curvature():
                fisher_losses(model(x), targets).mean().backward()
        for opt in optimizers:
            opt.zero_grad()
        (model(x) ** 3).mean().backward()
        decayed = weight_decay if weight_decay_mode == "gradient" else 0.0
        expected = []
        for i, layer in enumerate([first, last]):
            grad = grad_matrix(layer) + decayed * weight_matrix(layer).detach()
            direction = damped_kron_solve(*running[i], grad, damping + weight_decay)
            nu = trust_scale([direction], [grad], lr, kl_clip)  # this block alone
            assert nu < 1.0, "the test must exercise the trust-region clip"
            update = (1 - dampening) * nu * direction
            buffers[i] = update if buffers[i] is None else momentum * buffers[i] + update
            expected.append((weight_matrix(layer).detach() - lr * buffers[i], nu))
        for opt in optimizers:
            opt.step()
        for (weights, nu), layer, opt in zip(expected, [first, last], optimizers):
            torch.testing.assert_close(weight_matrix(layer).detach(), weights, rtol=1e-9, atol=1e-11)
            assert opt.last_trust_scale == pytest.approx(nu, rel=1e-9)


def test_an_optimizer_over_part_of_a_model_leaves_the_rest_untouched():
    torch.manual_seed(1)
    model = make_mlp()
    opt = KFACOptimizer(model, params=model[-1].parameters(), lr=0.1)
    before = [p.detach().clone() for p in model[0].parameters()]
    x, targets = torch.randn(8, 4), torch.randn(8, 3)
    with opt.record_curvature():
        fisher_losses(model(x), targets).mean().backward()
    opt.zero_grad()
    model(x).pow(2).mean().backward()
    opt.step()
    for param, old in zip(model[0].parameters(), before):
        torch.testing.assert_close(param.detach(), old, rtol=0, atol=0)
        assert param not in opt.state
    assert opt.steps == 1


class ScaledLinear(nn.Module):
    """A linear layer whose output is scaled by exp(s): s is a free parameter."""

    def __init__(self) -> None:
        super().__init__()
        self.linear = nn.Linear(4, 3)
        self.log_scale = nn.Parameter(torch.full((3,), 0.1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x) * self.log_scale.exp()


@pytest.mark.parametrize("weight_decay_mode, free_damping", [("gradient", None), ("damping", None), ("gradient", 0.2)])
def test_free_curvature_damping_steps_free_parameters_by_gradient_over_damping(weight_decay_mode, free_damping):
    """The free block's direction is (∇ + wd·θ)/(λ_f + wd), λ_f = ``free_damping`` or else λ, and it counts in the
    trust region's sum; the layer's block is damped by λ."""
    torch.manual_seed(2)
    model = ScaledLinear()
    lr, damping, weight_decay, kl_clip = 0.2, 1e-2, 1e-3, 1e-5
    opt = KFACOptimizer(
        model,
        lr=lr,
        momentum=0.0,
        damping=damping,
        kl_clip=kl_clip,
        weight_decay=weight_decay,
        inv_update_freq=1,
        free_curvature="damping",
        weight_decay_mode=weight_decay_mode,
        free_damping=free_damping,
    )
    x, targets = torch.randn(16, 4), torch.randn(16, 3)
    # oracle factors of the linear layer: its inputs, and the per-sample gradients at its output
    pre = model.linear(x).detach().requires_grad_()
    (grad_pre,) = torch.autograd.grad(fisher_losses(pre * model.log_scale.exp(), targets).sum(), [pre])
    inputs = torch.cat([x, torch.ones(16, 1)], dim=1)[:, None, :]
    a, g = kfac_factors(inputs, grad_pre[:, None, :])
    with opt.record_curvature():  # a plain backward: the free parameter needs no per-sample gradients here
        fisher_losses(model(x), targets).mean().backward()
    opt.zero_grad()
    (model(x) ** 3).mean().backward()
    decayed = weight_decay if weight_decay_mode == "gradient" else 0.0
    grad_w = grad_matrix(model.linear) + decayed * weight_matrix(model.linear).detach()
    grad_s = model.log_scale.grad[:, None] + decayed * model.log_scale.detach()[:, None]
    free = damping if free_damping is None else free_damping
    directions = [damped_kron_solve(a, g, grad_w, damping + weight_decay), grad_s / (free + weight_decay)]
    nu = trust_scale(directions, [grad_w, grad_s], lr, kl_clip)
    assert nu < 1.0
    expected_w = weight_matrix(model.linear).detach() - lr * nu * directions[0]
    expected_s = model.log_scale.detach()[:, None] - lr * nu * directions[1]
    opt.step()
    torch.testing.assert_close(weight_matrix(model.linear).detach(), expected_w, rtol=1e-9, atol=1e-11)
    torch.testing.assert_close(model.log_scale.detach()[:, None], expected_s, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(params="part"), "params holds part of Linear '0'"),
        (dict(params="foreign"), "invalid params; allowed: trainable parameters of `model`"),
        (dict(params="none"), "invalid params: empty; allowed: trainable parameters of `model`"),
        (dict(dampening=1.0), "invalid dampening=1.0; allowed: a float in \\[0, 1\\)"),
        (dict(free_curvature="diagonal"), "invalid free_curvature='diagonal'; allowed: one of \\('exact', 'damping'\\)"),
        (dict(weight_decay_mode="loss"), "invalid weight_decay_mode='loss'; allowed: one of \\('gradient', 'damping'\\)"),
        (dict(free_curvature="damping", damping=0.0), "invalid damping=0.0; allowed: > 0 \\(or weight_decay > 0\\)"),
        (dict(free_curvature="damping", free_damping=0.0), "invalid free_damping=0.0; allowed: > 0 \\(or weight_decay > 0"),
        (dict(free_damping=-0.1), "invalid free_damping=-0.1; allowed: a finite float >= 0 or None"),
        (dict(free_damping=float("nan")), "invalid free_damping=nan; allowed: a finite float >= 0 or None"),
        (dict(float32_eigh_dim=0), "invalid float32_eigh_dim=0; allowed: an int >= 1 or None"),
        (dict(float32_eigh_dim=256.0), "invalid float32_eigh_dim=256.0; allowed: an int >= 1 or None"),
    ],
)
def test_bad_options_name_the_parameter_and_the_allowed_values(kwargs, match):
    model = make_mlp()
    params = {"part": [model[0].weight], "foreign": list(make_mlp().parameters()), "none": []}
    if "params" in kwargs:
        kwargs = {**kwargs, "params": params[kwargs["params"]]}
    with pytest.raises(ValueError, match=match):
        KFACOptimizer(model, **kwargs)


def _wide_layer_step(float32_eigh_dim: int | None, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor, KFACOptimizer]:
    """One step of a 300-input linear layer in ``dtype``, and the oracle's float64 dense solve of the same step."""
    torch.manual_seed(0)
    layer = nn.Linear(300, 4).to(dtype)
    opt = KFACOptimizer(layer, lr=1.0, momentum=0.0, damping=1e-2, kl_clip=None, float32_eigh_dim=float32_eigh_dim)
    # correlated inputs: a factor with a spread of eigenvalues, as a layer's are
    x = (torch.randn(2048, 300) @ torch.randn(300, 300) / 300**0.5 + 0.1).to(dtype)
    targets = torch.randn(2048, 4, dtype=dtype)
    with opt.record_curvature():
        out = layer(x)
        fisher_losses(out, targets).mean().backward(retain_graph=True)
    opt.zero_grad()
    (out**2).mean().backward()
    grad = grad_matrix(layer).double()
    before = weight_matrix(layer).detach().double()
    pre = (x.double() @ before[:, :-1].T + before[:, -1]).detach().requires_grad_()
    (grad_out,) = torch.autograd.grad(fisher_losses(pre, targets.double()).sum(), [pre])
    a, g = kfac_factors(torch.cat([x.double(), torch.ones(2048, 1, dtype=torch.float64)], 1)[:, None], grad_out[:, None])
    expected = damped_kron_solve(a, g, grad, 1e-2)
    opt.step()
    return (before - weight_matrix(layer).detach().double()), expected, opt


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_wide_factors_are_decomposed_in_float32_within_a_stated_accuracy_of_the_float64_solve(dtype):
    """The default decomposes factors of side ≥ 256 in float32: on a float32 model the step stays within 2e-4 of
    the float64 dense solve (relative, in norm; measured 3.3e-5); with ``float32_eigh_dim=None`` as close as the
    model's float32 statistics allow (measured 1.0e-5); on a float64 model float64 throughout."""
    step, expected, opt = _wide_layer_step(256, dtype)
    a, g = opt.factors["0"] if "0" in opt.factors else next(iter(opt.factors.values()))
    assert (a.dim, a.eigh_dtype, g.dim, g.eigh_dtype) == (301, torch.float32, 4, torch.float64)
    error = float((step - expected).norm() / expected.norm())
    assert error < (2e-4 if dtype == torch.float32 else 1e-9)
    exact_step, _, exact = _wide_layer_step(None, dtype)
    assert all(f.eigh_dtype == torch.float64 for pair in exact.factors.values() for f in pair)
    exact_error = float((exact_step - expected).norm() / expected.norm())
    assert exact_error < (5e-5 if dtype == torch.float32 else 1e-9)
    if dtype == torch.float32:
        assert exact_error < error  # float64 is the closer one: the check could fail


def _async_run(steps: int, resume_at: int | None = None, drop_pending: bool = False) -> list[list[torch.Tensor]]:
    """Weight matrices after each of ``steps`` steps with ``eigh_async=True`` and ``inv_update_freq=2``; at
    ``resume_at`` the optimizer is replaced by a new one loaded from its state dict."""
    torch.manual_seed(0)
    model = make_mlp()
    kwargs = dict(lr=0.3, momentum=0.5, stat_decay=0.8, damping=1e-2, kl_clip=None, inv_update_freq=2, eigh_async=True)
    opt = KFACOptimizer(model, **kwargs)
    after = []
    for step in range(steps):
        if step == resume_at:
            state = opt.state_dict()
            if drop_pending:
                state["kfac"]["pending_decompositions"] = None
            opt = KFACOptimizer(model, **kwargs)
            opt.load_state_dict(state)
        x, targets = torch.randn(16, 4), torch.randn(16, 3)
        with opt.record_curvature():
            out = model(x)
            fisher_losses(out, targets).mean().backward(retain_graph=True)
        opt.zero_grad()
        (out**3).mean().backward()
        opt.step()
        after.append([weight_matrix(model[0]).detach().clone(), weight_matrix(model[-1]).detach().clone()])
    return after


def test_eigh_async_steps_with_the_eigenbases_of_the_previous_refresh():
    """With eigh_async, steps [2j, 2j + 2) of inv_update_freq = 2 use the factors of step 2(j − 1) (step 0's for
    j = 0): the dense solve with those factors, every step."""
    torch.manual_seed(0)
    model = make_mlp()
    lr, damping, decay, momentum = 0.3, 1e-2, 0.8, 0.5
    opt = KFACOptimizer(
        model, lr=lr, momentum=momentum, stat_decay=decay, damping=damping, kl_clip=None, inv_update_freq=2, eigh_async=True
    )
    layers = [model[0], model[-1]]
    running: list[list[torch.Tensor]] = []
    at_refresh: dict[int, list[list[torch.Tensor]]] = {}
    buffers: list[torch.Tensor | None] = [None, None]
    for step in range(7):
        x, targets = torch.randn(16, 4), torch.randn(16, 3)
        fold_running_factors(running, oracle_rows(model, x, targets), decay)
        if step % 2 == 0:
            at_refresh[step] = [[a.clone(), g.clone()] for a, g in running]
        frozen = at_refresh[max(0, step - step % 2 - 2)]
        with opt.record_curvature():
            out = model(x)
            fisher_losses(out, targets).mean().backward(retain_graph=True)
        opt.zero_grad()
        (out**3).mean().backward()
        grads = [grad_matrix(layer) for layer in layers]
        before = [weight_matrix(layer).detach().clone() for layer in layers]
        expected = []
        for i, ((a, g), grad) in enumerate(zip(frozen, grads)):
            direction = damped_kron_solve(a, g, grad, damping)
            buffers[i] = direction if buffers[i] is None else momentum * buffers[i] + direction
            expected.append(before[i] - lr * buffers[i])
        opt.step()
        for i, layer in enumerate(layers):
            torch.testing.assert_close(weight_matrix(layer).detach(), expected[i], rtol=1e-9, atol=1e-11)


def test_eigh_async_resumes_from_a_state_dict_as_if_never_interrupted():
    """The decompositions in flight travel in the state dict: the steps after a reload at an odd step (between two
    refreshes) and at an even one (a refresh) are those, bit for bit, of the run that went on."""
    straight = _async_run(7)
    for resume_at in (3, 4):
        for mine, theirs in zip(_async_run(7, resume_at=resume_at), straight):
            for a, b in zip(mine, theirs):
                torch.testing.assert_close(a, b, rtol=0, atol=0)
    # the check can fail: resumed without the decompositions in flight, the run parts from the one that went on
    resumed = _async_run(7, resume_at=3, drop_pending=True)
    assert not torch.equal(resumed[-1][0], straight[-1][0])


def test_eigh_async_with_factors_assigned_to_processes_is_refused():
    from types import SimpleNamespace

    for mode, refused in (("assigned", True), ("everywhere", False)):
        distributed = SimpleNamespace(decompose_mode=mode)
        if refused:
            with pytest.raises(ValueError, match="invalid eigh_async=True with DataParallel\\(decompose='assigned'\\)"):
                KFACOptimizer(make_mlp(), eigh_async=True, distributed=distributed)  # type: ignore[arg-type]
        else:
            KFACOptimizer(make_mlp(), eigh_async=True, distributed=distributed)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="invalid eigh_async='yes'; allowed: True or False"):
        KFACOptimizer(make_mlp(), eigh_async="yes")  # type: ignore[arg-type]


def _async_steps(opt: KFACOptimizer, model: nn.Sequential, steps: int, nan_at: int | None = None) -> None:
    for step in range(steps):
        x, targets = torch.randn(16, 4), torch.randn(16, 3)
        with opt.record_curvature():
            out = model(x)
            fisher_losses(out, targets).mean().backward(retain_graph=True)
        opt.zero_grad()
        (out**3).mean().backward()
        if step == nan_at:
            model[0].weight.grad[0, 0] = float("nan")
        opt.step()


def test_an_error_in_the_background_thread_counts_as_failed_decompositions_and_training_goes_on(monkeypatch, caplog):
    import threading

    from sb3_kfac.kfac.factors import Factor

    decomposition_of = Factor.decomposition_of

    def failing_in_the_thread(self, value, eigh_dtype=None):
        if threading.current_thread() is not threading.main_thread():
            raise ValueError("injected")
        return decomposition_of(self, value, eigh_dtype)

    monkeypatch.setattr(Factor, "decomposition_of", failing_in_the_thread)
    torch.manual_seed(0)
    model = make_mlp()
    opt = KFACOptimizer(model, kl_clip=None, inv_update_freq=1, eigh_async=True)
    _async_steps(opt, model, 1)
    before = {name: [f.eigvecs.clone() for f in pair] for name, pair in opt.factors.items()}
    _async_steps(opt, model, 3)
    assert opt.eigh_failures == 3 * 4  # each refresh after the first: the 2 factors of 2 layers
    assert opt.steps == 4 and opt.skipped_steps == 0
    for name, pair in opt.factors.items():  # the first, synchronous, decompositions stay in use
        for factor, eigvecs in zip(pair, before[name]):
            torch.testing.assert_close(factor.eigvecs, eigvecs, rtol=0, atol=0)
    assert opt.state_dict()["kfac"]["pending_decompositions"] is not None  # saving works
    assert "the background eigendecompositions failed" in caplog.text


def test_eigh_async_switched_off_drops_what_is_in_flight_and_loads_across_modes():
    torch.manual_seed(0)
    model = make_mlp()
    opt = KFACOptimizer(model, kl_clip=None, inv_update_freq=2, eigh_async=True)
    _async_steps(opt, model, 3)
    assert opt.state_dict()["kfac"]["pending_decompositions"] is not None
    opt.eigh_async = False
    assert opt.state_dict()["kfac"]["pending_decompositions"] is None
    opt.eigh_async = True  # nothing stale comes back
    assert opt.state_dict()["kfac"]["pending_decompositions"] is None
    # a synchronous optimizer's state in an asynchronous one and the reverse: each goes on in its own mode
    _async_steps(opt, model, 2)
    synchronous = KFACOptimizer(model, kl_clip=None, inv_update_freq=2)
    synchronous.load_state_dict(opt.state_dict())
    assert synchronous.state_dict()["kfac"]["pending_decompositions"] is None
    _async_steps(synchronous, model, 2)
    asynchronous = KFACOptimizer(model, kl_clip=None, inv_update_freq=2, eigh_async=True)
    asynchronous.load_state_dict(synchronous.state_dict())
    _async_steps(asynchronous, model, 2)
    assert asynchronous.steps == 9 and asynchronous.eigh_failures == 0


def test_a_step_skipped_at_a_refresh_hands_nothing_to_the_thread():
    """The retried refresh then installs nothing new and hands over the factors it steps from: the lag stays one
    refresh period."""
    torch.manual_seed(0)
    model = make_mlp()
    opt = KFACOptimizer(model, kl_clip=None, inv_update_freq=2, eigh_async=True)
    _async_steps(opt, model, 2)
    handed_over = opt._background.peek()  # step 0's factors, for step 2
    _async_steps(opt, model, 1, nan_at=0)  # step 2, a refresh, skipped
    assert opt.skipped_steps == 1 and opt.steps == 2
    assert opt._background.peek() is None  # installed, and nothing new handed over
    assert handed_over is not None
    _async_steps(opt, model, 1)  # step 2 again
    assert opt.steps == 3 and opt._background.peek() is not None
