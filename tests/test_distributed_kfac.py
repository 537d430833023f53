"""Data-parallel K-FAC (sb3_kfac.kfac.distributed): 2 processes on gloo against 1 process on all the samples.

Each process records the curvature of its own samples and takes its own gradient; with the statistics and the
gradients averaged, weighted by the samples behind them, the 2 processes must take the step that 1 process takes
on the union of their samples. The split is uneven (40 and 24 samples), so that an unweighted average fails.
"""

from __future__ import annotations

import datetime
import time
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch import nn

from sb3_kfac.kfac import KFACOptimizer
from sb3_kfac.kfac.distributed import DataParallel, all_reduce_gradients, assign

SPLIT = (40, 24)
STEPS = 3


class Net(nn.Module):
    """Two Linear layers and a free parameter (an output offset, whose Fisher block is diagonal here)."""

    def __init__(self) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(5, 8), nn.Tanh(), nn.Linear(8, 3))
        self.offset = nn.Parameter(torch.zeros(3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.offset


def _problem() -> tuple[nn.Module, torch.Tensor, torch.Tensor, list[torch.Tensor]]:
    torch.manual_seed(0)
    model = Net()
    generator = torch.Generator().manual_seed(1)
    n = sum(SPLIT)
    x, y = torch.randn(n, 5, generator=generator), torch.randn(n, 3, generator=generator)
    noise = [torch.randn(n, 3, generator=generator) for _ in range(STEPS)]  # the Fisher loss's sampled targets
    return model, x, y, noise


def _train(optimizer: KFACOptimizer, model: nn.Module, x, y, noise, rows: slice, world: bool, poison: int = -1) -> None:
    for step in range(STEPS):
        inputs = x[rows] * (float("nan") if step == poison else 1.0)
        with optimizer.record_curvature() as curvature:
            out = model(inputs)
            sampled = out.detach() + noise[step][rows]
            curvature.backward_per_sample(0.5 * ((out - sampled) ** 2).sum(1))
        optimizer.zero_grad()
        ((model(inputs) - y[rows]) ** 2).sum(1).mean().backward()
        if world:
            all_reduce_gradients(model.parameters(), samples=rows.stop - rows.start)
        optimizer.step()


def _settings() -> dict:
    return dict(lr=0.1, inv_update_freq=1, kl_clip=1e-2, weight_decay=1e-3, stat_decay=0.9, max_dense_dim=2)


def _worker(rank: int, store: str, out: str, mode: str) -> None:
    torch.set_num_threads(1)
    dist.init_process_group(
        "gloo", init_method=f"file://{store}", rank=rank, world_size=2, timeout=datetime.timedelta(seconds=60)
    )
    try:
        model, x, y, noise = _problem()
        decompose = "assigned" if mode == "nan" else mode
        optimizer = KFACOptimizer(model, distributed=DataParallel(decompose=decompose), **_settings())
        start = sum(SPLIT[:rank])
        poison = 1 if mode == "nan" and rank == 1 else -1  # one process's second batch is all NaN
        _train(optimizer, model, x, y, noise, slice(start, start + SPLIT[rank]), world=True, poison=poison)
        state = optimizer.state_dict()["kfac"]
        torch.save(
            {"params": [p.detach() for p in model.parameters()], "kfac": state, "rejected": optimizer.rejected_statistics}, out
        )
    finally:
        dist.destroy_process_group()


def _run_two(tmp_path: Path, mode: str) -> list[dict]:
    outs = [str(tmp_path / f"rank{r}.pt") for r in range(2)]
    processes = []
    ctx = mp.get_context("spawn")
    for rank in range(2):
        process = ctx.Process(target=_worker, args=(rank, str(tmp_path / "store"), outs[rank], mode))
        process.start()
        processes.append(process)
    deadline = time.monotonic() + 120
    for process in processes:
        process.join(max(1.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            process.kill()
    assert all(p.exitcode == 0 for p in processes), [p.exitcode for p in processes]
    return [torch.load(path) for path in outs]


@pytest.mark.parametrize("mode", ["assigned", "everywhere"])
def test_two_processes_step_as_one_process_on_all_their_samples(mode, tmp_path):
    ranks = _run_two(tmp_path, mode)
    model, x, y, noise = _problem()
    optimizer = KFACOptimizer(model, **_settings())
    _train(optimizer, model, x, y, noise, slice(0, sum(SPLIT)), world=False)
    # the processes agree to the bit: they hold the same factors and take the same step
    for a, b in zip(ranks[0]["params"], ranks[1]["params"]):
        assert torch.equal(a, b)
    # and they step as one process does: the same statistics, summed in another order
    for param, distributed in zip(model.parameters(), ranks[0]["params"]):
        torch.testing.assert_close(distributed, param.detach(), rtol=1e-5, atol=1e-6)
    for name, factors in optimizer.state_dict()["kfac"]["factors"].items():
        for side in ("A", "G"):
            torch.testing.assert_close(
                ranks[0]["kfac"]["factors"][name][side]["value"], factors[side]["value"], rtol=1e-5, atol=1e-7
            )
    assert ranks[0]["kfac"]["steps"] == STEPS and ranks[0]["kfac"]["skipped_steps"] == 0


def test_a_process_s_non_finite_batch_is_rejected_by_every_process_alike(tmp_path):
    """Rank 1's second batch is NaN: the averaged statistics and gradient are NaN on both processes, so both
    reject the statistics and skip the step, and they stay identical (no process goes on alone)."""
    ranks = _run_two(tmp_path, "nan")
    for a, b in zip(ranks[0]["params"], ranks[1]["params"]):
        assert torch.equal(a, b) and torch.isfinite(a).all()
    for rank in ranks:
        assert rank["kfac"]["skipped_steps"] == 1 and rank["kfac"]["steps"] == STEPS - 1
        assert rank["rejected"] == 3  # the three blocks' statistics of the poisoned recording


def test_eigendecompositions_are_spread_within_the_greedy_bound_of_the_best_split():
    """Largest first to the least loaded is within 4/3 of the best split's largest load (Graham's bound for LPT);
    the best split is found by trying them all."""
    import itertools

    for dims, world in [([64, 8, 64, 3, 32], 2), ([256, 65, 64, 64, 17, 3, 3], 3), ([10], 4), ([5, 5, 5, 5], 2)]:
        owners = assign(dims, world)
        assert owners == assign(dims, world) and all(0 <= o < world for o in owners)
        load = max(sum(d**3 for d, o in zip(dims, owners) if o == r) for r in range(world))
        best = min(
            max(sum(d**3 for d, o in zip(dims, split) if o == r) for r in range(world))
            for split in itertools.product(range(world), repeat=len(dims))
        )
        assert load <= 4 / 3 * best
    assert sorted(assign([5, 5, 5, 5], 2)) == [0, 0, 1, 1]


def test_data_parallel_needs_a_known_mode_and_an_initialized_process_group():
    with pytest.raises(ValueError, match=r"invalid decompose='some'; allowed: one of \('assigned', 'everywhere'\)"):
        DataParallel(decompose="some")
    with pytest.raises(RuntimeError, match="torch.distributed is not initialized; call torch.distributed.init_process_group"):
        DataParallel()
