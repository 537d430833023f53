"""Which parameters get which block, and the layer helpers' less common paths."""

from __future__ import annotations

import copy
import pickle

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer
from sb3_kfac.kfac import layers
from tests.oracles import conv_patches, homogeneous

pytestmark = pytest.mark.usefixtures("float64")


def test_blocks_of_a_mixed_model():
    tied_a, tied_b = nn.Linear(3, 3), nn.Linear(3, 3, bias=False)
    tied_b.weight = tied_a.weight  # one parameter in two modules: free parameter
    model = nn.Sequential(
        nn.Conv2d(1, 2, 3),  # Kronecker factors
        nn.Conv2d(2, 2, 3, groups=2),  # grouped: free parameters
        nn.Conv2d(2, 2, 3, padding="same"),  # asymmetric padding possible: free parameters
        nn.Conv2d(2, 2, 3, padding="valid"),  # no padding: Kronecker factors
        nn.Flatten(),
        tied_a,
        tied_b,
        nn.Linear(3, 2, bias=False),
    )
    with pytest.warns(UserWarning) as record:
        opt = KFACOptimizer(model)
    messages = " ".join(str(w.message) for w in record)
    assert "'1' gets free-parameter" in messages and "'5' gets free-parameter Fisher blocks: its weight is shared" in messages
    assert [h.name for h in opt.registration.module_helpers] == ["0", "3", "7"]
    assert {h.name for h in opt.registration.free_helpers} == {
        "1.weight",
        "1.bias",
        "2.weight",
        "2.bias",
        "5.weight",
        "5.bias",
    }
    assert opt.factors["7"][0].dim == 3  # no bias: no homogeneous coordinate
    assert sum(p.numel() for h in opt.registration.helpers for p in h.params) == sum(p.numel() for p in model.parameters())


def test_conv_a_statistic_is_the_same_in_chunks(monkeypatch):
    torch.manual_seed(0)
    conv = nn.Conv2d(2, 3, kernel_size=3, stride=2, padding=1)
    x = torch.randn(5, 2, 7, 7)
    helper = layers.Conv2dHelper("conv", conv, [conv.weight, conv.bias])
    reference = homogeneous(conv_patches(x, 3, 2, 1).reshape(-1, 18))
    whole, rows = helper.a_statistic(x)
    monkeypatch.setattr(layers, "_UNFOLD_CHUNK_ELEMENTS", 2 * 7 * 7 * 9 * 2)  # two samples a chunk
    chunked, chunked_rows = helper.a_statistic(x)
    assert rows == chunked_rows == reference.shape[0]
    torch.testing.assert_close(whole, reference.T @ reference)
    torch.testing.assert_close(chunked, whole)


def test_linear_on_sequences_treats_extra_dims_as_positions():
    torch.manual_seed(1)
    layer = nn.Linear(3, 2)
    opt = KFACOptimizer(layer)
    x = torch.randn(4, 5, 3)  # (batch, positions, features)
    with opt.record_curvature():
        out = layer(x)
        (out**2).sum(dim=(1, 2)).mean().backward()
    rows = homogeneous(x.reshape(-1, 3))
    grads = 2 * out.detach()  # ∂ℓᵢ/∂s_{i,t} for ℓᵢ = Σ_t ‖s_{i,t}‖²
    a, g = opt.factors["Linear"]
    torch.testing.assert_close(a.value, rows.T @ rows / 20)
    torch.testing.assert_close(g.value, torch.einsum("bti,btj->ij", grads, grads) / 4)


def test_copied_and_pickled_models_do_not_feed_the_optimizer():
    model = nn.Sequential(nn.Linear(3, 2))
    opt = KFACOptimizer(model)
    for clone in (copy.deepcopy(model), pickle.loads(pickle.dumps(model))):
        with opt.record_curvature():
            clone(torch.randn(4, 3)).sum().backward()
    assert opt.factors["0"][0].value is None
    with opt.record_curvature():
        model(torch.randn(4, 3)).sum().backward()
    assert opt.factors["0"][0].value is not None


def test_unbatched_inputs_count_as_one_sample():
    torch.manual_seed(2)
    for model, x in [(nn.Linear(3, 2), torch.randn(3)), (nn.Conv2d(2, 3, 3), torch.randn(2, 5, 5))]:
        twin = copy.deepcopy(model)
        opt, twin_opt = KFACOptimizer(model), KFACOptimizer(twin)
        with opt.record_curvature():
            (model(x) ** 2).sum().backward()
        with twin_opt.record_curvature():
            (twin(x.unsqueeze(0)) ** 2).sum().backward()
        ((a, g),) = opt.factors.values()
        ((twin_a, twin_g),) = twin_opt.factors.values()
        torch.testing.assert_close(a.value, twin_a.value)
        torch.testing.assert_close(g.value, twin_g.value)


class _Affine(nn.Module):
    """A layer that no helper knows: y = x Wᵀ + b, as nn.Linear computes it, from its own module type."""

    def __init__(self, in_features: int, out_features: int) -> None:
        super().__init__()
        reference = nn.Linear(in_features, out_features)
        self.in_features, self.out_features = in_features, out_features
        self.weight, self.bias = reference.weight, reference.bias

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.linear(x, self.weight, self.bias)


def _one_step(model: nn.Module, x: torch.Tensor) -> KFACOptimizer:
    opt = KFACOptimizer(model, lr=0.1, kl_clip=None, momentum=0.0)
    with opt.record_curvature():
        out = model(x)
        (0.5 * (out - torch.randn_like(out, generator=torch.Generator().manual_seed(1))) ** 2).sum(1).mean().backward()
    opt.step()
    return opt


def test_a_layer_type_registered_with_a_helper_gets_kronecker_factors(monkeypatch):
    """A new layer type is one registration: the layer then gets the factors and the step an nn.Linear with the
    same weights gets; unregistered, its weight and bias are free parameters."""
    monkeypatch.setattr(layers, "_LAYER_HELPERS", dict(layers._LAYER_HELPERS))  # the registry as it was, afterwards
    torch.manual_seed(0)
    affine = _Affine(5, 3)
    linear = nn.Linear(5, 3)
    with torch.no_grad():
        linear.weight.copy_(affine.weight)
        linear.bias.copy_(affine.bias)
    x = torch.randn(32, 5)
    unregistered = KFACOptimizer(copy.deepcopy(affine))
    assert [h.a_dim for h in unregistered.registration.helpers] == [1, 1]  # two free parameters

    from sb3_kfac.kfac import register_layer_helper

    register_layer_helper(_Affine, layers.LinearHelper)
    mine, theirs = _one_step(affine, x), _one_step(linear, x)
    (name,) = mine.factors
    for factor, reference in zip(mine.factors[name], theirs.factors["Linear"]):
        torch.testing.assert_close(factor.value, reference.value)
    torch.testing.assert_close(affine.weight, linear.weight)
    torch.testing.assert_close(affine.bias, linear.bias)
    with pytest.raises(TypeError, match="invalid helper_type=.*allowed: a subclass of ModuleHelper"):
        register_layer_helper(_Affine, layers.FreeParameterHelper)
    with pytest.raises(TypeError, match="invalid module_type=.*allowed: a subclass of nn.Module"):
        register_layer_helper(int, layers.LinearHelper)
