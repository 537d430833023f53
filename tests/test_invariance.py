"""With tiny damping a K-FAC step is invariant, in function space, to an affine reparametrization of a
layer's input: x' = M x + c with W' = W M⁻¹, b' = b − W M⁻¹ c computes the same function, and K-FAC moves
both to the same new function. Plain gradient descent does not."""

from __future__ import annotations

import copy

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer

pytestmark = pytest.mark.usefixtures("float64")


def make_pair():
    torch.manual_seed(0)
    model = nn.Sequential(nn.Linear(4, 6), nn.Tanh(), nn.Linear(6, 3))
    transform = torch.randn(4, 4) + 3 * torch.eye(4)
    shift = torch.randn(4)
    reparam = copy.deepcopy(model)
    with torch.no_grad():
        inverse = torch.linalg.inv(transform)
        reparam[0].weight.copy_(model[0].weight @ inverse)
        reparam[0].bias.copy_(model[0].bias - model[0].weight @ inverse @ shift)
    return model, reparam, lambda x: x @ transform.T + shift


def train(model, inputs, targets, noise, make_opt, steps=3):
    opt = make_opt(model)
    for x, t, eps in zip(inputs[:steps], targets[:steps], noise[:steps]):
        if isinstance(opt, KFACOptimizer):
            with opt.record_curvature():
                out = model(x)
                # Gaussian Fisher loss with actions sampled from the model: the noise is shared by both models
                sampled = out.detach() + eps
                (0.5 * ((sampled - out) ** 2).sum(1)).mean().backward(retain_graph=True)
        else:
            out = model(x)
        opt.zero_grad()
        ((out - t) ** 2).sum(1).mean().backward()
        opt.step()


def test_kfac_step_is_invariant_to_affine_input_reparametrization():
    model, reparam, transform = make_pair()
    inputs = [torch.randn(64, 4) for _ in range(3)]
    targets = [torch.randn(64, 3) for _ in range(3)]
    noise = [torch.randn(64, 3) for _ in range(3)]
    probe = torch.randn(10, 4)
    torch.testing.assert_close(model(probe), reparam(transform(probe)))

    def kfac(m):
        return KFACOptimizer(m, lr=0.2, momentum=0.0, damping=1e-10, kl_clip=None, inv_update_freq=1, stat_decay=0.5)

    start = model(probe).detach()
    train(model, inputs, targets, noise, kfac)
    train(reparam, [transform(x) for x in inputs], targets, noise, kfac)
    moved = (model(probe) - start).abs().max()
    assert moved > 1e-2, "the steps must change the function for the comparison to mean anything"
    torch.testing.assert_close(model(probe), reparam(transform(probe)), rtol=1e-6, atol=1e-7)


def test_sgd_step_is_not_invariant():
    model, reparam, transform = make_pair()
    inputs = [torch.randn(64, 4) for _ in range(3)]
    targets = [torch.randn(64, 3) for _ in range(3)]

    def sgd(m):
        return torch.optim.SGD(m.parameters(), lr=0.2)

    train(model, inputs, targets, [None] * 3, sgd)
    train(reparam, [transform(x) for x in inputs], targets, [None] * 3, sgd)
    probe = torch.randn(10, 4)
    assert (model(probe) - reparam(transform(probe))).abs().max() > 1e-3
