"""state_dict round trips through torch.save / torch.load(weights_only=True) and across devices."""

from __future__ import annotations

import copy
import io

import pytest
import torch
from torch import nn

from sb3_kfac import KFACOptimizer

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


class Policy(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(4, 8), nn.Tanh(), nn.Linear(8, 2))
        self.log_std = nn.Parameter(torch.zeros(2))


def update(model: Policy, opt: KFACOptimizer, seed: int) -> None:
    device = model.log_std.device
    generator = torch.Generator().manual_seed(seed)
    x = torch.randn(32, 4, generator=generator).to(device)
    noise = torch.randn(32, 2, generator=generator).to(device)
    with opt.record_curvature() as curvature:
        mean = model.net(x)
        actions = (mean + noise * model.log_std.exp()).detach()
        nll = (0.5 * ((actions - mean) / model.log_std.exp()) ** 2 + model.log_std).sum(1)
        curvature.backward_per_sample(nll, retain_graph=True)
    opt.zero_grad()
    ((mean - 1.0) ** 2).mean().add(model.log_std.square().sum()).backward()
    opt.step()


def make(inv_update_freq: int = 3) -> tuple[Policy, KFACOptimizer]:
    torch.manual_seed(0)
    model = Policy()
    return model, KFACOptimizer(model, lr=0.1, momentum=0.9, inv_update_freq=inv_update_freq, weight_decay=1e-3)


@pytest.mark.parametrize("device", DEVICES)
def test_round_trip_through_weights_only_load_continues_identically(device):
    model, opt = make()
    for seed in range(4):  # 4 steps with inv_update_freq 3: the eigenbases in use are one step stale
        update(model, opt, seed)
    buffer = io.BytesIO()
    torch.save({"model": model.state_dict(), "opt": opt.state_dict()}, buffer)
    buffer.seek(0)
    saved = torch.load(buffer, weights_only=True)

    restored = Policy().to(device)
    restored.load_state_dict(saved["model"])
    restored_opt = KFACOptimizer(restored, lr=0.1, momentum=0.9, inv_update_freq=3, weight_decay=1e-3)
    restored_opt.load_state_dict(saved["opt"])
    assert restored_opt.steps == 4
    for name, (a, g) in opt.factors.items():
        ra, rg = restored_opt.factors[name]
        for mine, theirs in [(a.value, ra.value), (g.value, rg.value), (g.eigvecs, rg.eigvecs), (a.eigvals, ra.eigvals)]:
            assert theirs.device.type == device
            torch.testing.assert_close(theirs.cpu(), mine)

    for seed in range(4, 6):
        update(model, opt, seed)
        update(restored, restored_opt, seed)
    for p, q in zip(model.parameters(), restored.parameters()):
        torch.testing.assert_close(q.detach().cpu(), p.detach(), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("device", DEVICES)
def test_training_continues_after_moving_the_model(device):
    model, opt = make(inv_update_freq=1)
    reference = copy.deepcopy(model)
    reference_opt = KFACOptimizer(reference, lr=0.1, momentum=0.9, inv_update_freq=1, weight_decay=1e-3)
    for seed in range(2):
        update(model, opt, seed)
        update(reference, reference_opt, seed)
    model.to(device)
    update(model, opt, 2)
    update(reference, reference_opt, 2)
    for a, g in opt.factors.values():
        assert a.value.device.type == device and g.value.device.type == device
    for p, q in zip(model.parameters(), reference.parameters()):
        torch.testing.assert_close(p.detach().cpu(), q.detach(), rtol=1e-5, atol=1e-6)


def test_loading_a_state_dict_of_another_model_names_the_blocks():
    _, opt = make()
    other = KFACOptimizer(nn.Linear(3, 3))
    with pytest.raises(ValueError, match="saved blocks do not match"):
        opt.load_state_dict(other.state_dict())
    with pytest.raises(ValueError, match="no 'kfac' entry"):
        opt.load_state_dict(torch.optim.SGD(nn.Linear(1, 1).parameters(), lr=1).state_dict())
