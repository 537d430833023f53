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
from torch import nn

from sb3_kfac.kfac import Factor, KFACOptimizer
from sb3_kfac.kfac.distributed import DataParallel, assign
from tests._processes import rank_context

SPLIT = (40, 24)
STEPS = 3


class Net(nn.Module):
    """Two Linear layers, a one-input Linear without bias (its A factor is 1×1, recorded like a wider layer's, not a
    free parameter's fixed identity) and a free parameter (an output offset, whose Fisher block is diagonal here)."""

    def __init__(self) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(5, 8), nn.Tanh(), nn.Linear(8, 3))
        self.gate = nn.Linear(1, 3, bias=False)
        self.offset = nn.Parameter(torch.zeros(3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.gate(x[:, :1]) + self.offset


def _problem(dtype: torch.dtype = torch.float32) -> tuple[nn.Module, torch.Tensor, torch.Tensor, list[torch.Tensor]]:
    torch.manual_seed(0)
    model = Net().to(dtype)
    generator = torch.Generator().manual_seed(1)
    n = sum(SPLIT)
    x, y = torch.randn(n, 5, generator=generator), torch.randn(n, 3, generator=generator)
    noise = [torch.randn(n, 3, generator=generator) for _ in range(STEPS)]  # the Fisher loss's sampled targets
    return model, x.to(dtype), y.to(dtype), [n.to(dtype) for n in noise]


def _train(optimizer: KFACOptimizer, model: nn.Module, x, y, noise, rows: list[slice], world: bool, poison: int = -1) -> None:
    """STEPS steps, step k on the samples ``rows[k]``: a recording (none on an empty slice), a gradient, a step."""
    for step in range(STEPS):
        part = rows[step]
        inputs = x[part] * (float("nan") if step == poison else 1.0)
        with optimizer.record_curvature() as curvature:
            if len(inputs):
                out = model(inputs)
                sampled = out.detach() + noise[step][part]
                curvature.backward_per_sample(0.5 * ((out - sampled) ** 2).sum(1))
        optimizer.zero_grad()
        if len(inputs):
            ((model(inputs) - y[part]) ** 2).sum(1).mean().backward()
        if world:
            optimizer.distributed.all_reduce_gradients(model.parameters(), samples=len(inputs))
        optimizer.step()


def _rows(rank: int | None, mode: str) -> list[slice]:
    """Each step's samples of process ``rank`` (None: one process, every process's samples)."""
    if rank is None:
        return [slice(0, SPLIT[0]) if mode == "empty" and step == 1 else slice(0, sum(SPLIT)) for step in range(STEPS)]
    start = sum(SPLIT[:rank])
    mine = slice(start, start + SPLIT[rank])
    return [slice(start, start) if mode == "empty" and rank == 1 and step == 1 else mine for step in range(STEPS)]


def _settings() -> dict:
    return dict(lr=0.1, inv_update_freq=1, kl_clip=1e-2, weight_decay=1e-3, stat_decay=0.9, max_dense_dim=2)


def _worker(rank: int, store: str, out: str, mode: str) -> None:
    torch.set_num_threads(1)
    dist.init_process_group(
        "gloo", init_method=f"file://{store}", rank=rank, world_size=2, timeout=datetime.timedelta(seconds=60)
    )
    dense_decompositions = [0]
    decompose = Factor.decompose

    def counted(factor: Factor) -> bool:
        dense_decompositions[0] += not factor.diagonal
        return decompose(factor)

    Factor.decompose = counted  # type: ignore[method-assign]
    try:
        model, x, y, noise = _problem(torch.float64 if mode == "float64" else torch.float32)
        settings = _settings()
        if mode == "mismatch" and rank == 1:
            settings["max_dense_dim"] = 4  # another block layout: the offset's G is dense here
        parallel = DataParallel(decompose="everywhere" if mode == "everywhere" else "assigned")
        parallel.broadcast_parameters(model.parameters())
        optimizer = KFACOptimizer(model, distributed=parallel, **settings)
        poison = 1 if mode == "nan" and rank == 1 else -1  # one process's second batch is all NaN
        try:
            _train(optimizer, model, x, y, noise, _rows(rank, mode), world=True, poison=poison)
        except RuntimeError as error:
            torch.save({"error": str(error)}, out)
            return
        result = {"params": [p.detach() for p in model.parameters()], "kfac": optimizer.state_dict()["kfac"]}
        result.update(rejected=optimizer.rejected_statistics, dense_decompositions=dense_decompositions[0])
        torch.save(result, out)
    finally:
        dist.destroy_process_group()


def _run_two(tmp_path: Path, mode: str) -> list[dict]:
    outs = [str(tmp_path / f"rank{r}.pt") for r in range(2)]
    processes = []
    ctx = rank_context()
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


@pytest.mark.parametrize("mode", ["assigned", "everywhere", "empty", "float64"])
def test_two_processes_step_as_one_process_on_all_their_samples(mode, tmp_path):
    """ "empty": process 1 has no samples in the second step (it records nothing, its gradient counts 0);
    "float64": a double-precision model."""
    ranks = _run_two(tmp_path, mode)
    model, x, y, noise = _problem(torch.float64 if mode == "float64" else torch.float32)
    optimizer = KFACOptimizer(model, **_settings())
    single = [0]
    decompose = Factor.decompose

    def counted(factor: Factor) -> bool:
        single[0] += not factor.diagonal
        return decompose(factor)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Factor, "decompose", counted)
        _train(optimizer, model, x, y, noise, _rows(None, mode), world=False)
    # the processes agree to the bit: they hold the same factors and take the same step
    for a, b in zip(ranks[0]["params"], ranks[1]["params"]):
        assert torch.equal(a, b)
    # and they step as one process does: the same statistics, summed in another order
    for param, distributed in zip(model.parameters(), ranks[0]["params"]):
        torch.testing.assert_close(distributed, param.detach(), rtol=1e-5, atol=1e-6)
    for name, factors in optimizer.state_dict()["kfac"]["factors"].items():
        for side in ("A", "G"):
            expected = factors[side]["value"]
            torch.testing.assert_close(ranks[0]["kfac"]["factors"][name][side]["value"], expected, rtol=1e-5, atol=1e-7)
    assert ranks[0]["kfac"]["steps"] == STEPS and ranks[0]["kfac"]["skipped_steps"] == 0
    # "assigned" spreads the dense eigendecompositions: together the processes do what one process does, once
    counts = [rank["dense_decompositions"] for rank in ranks]
    if mode == "everywhere":
        assert counts == [single[0], single[0]]
    else:
        assert sum(counts) == single[0] and 0 < counts[0] < single[0]


@pytest.mark.fault(
    family="distributed",
    fault="processes whose K-FAC optimizers differ (other blocks, or another step count)",
    outcome="every process stops with an error saying so, before any statistics are exchanged",
)
def test_processes_whose_optimizers_differ_stop_with_an_error_before_exchanging_statistics(tmp_path):
    ranks = _run_two(tmp_path, "mismatch")
    for rank in ranks:
        assert "the processes' optimizers differ (their blocks, or their number of steps)" in rank["error"]


@pytest.mark.fault(
    family="distributed",
    fault="one process's batch is NaN",
    outcome="every process rejects the averaged statistics and skips the step alike: the ranks stay identical and finite",
)
def test_a_process_s_non_finite_batch_is_rejected_by_every_process_alike(tmp_path):
    """Rank 1's second batch is NaN: the averaged statistics and gradient are NaN on both processes, so both
    reject the statistics and skip the step, and they stay identical (no process goes on alone)."""
    ranks = _run_two(tmp_path, "nan")
    for a, b in zip(ranks[0]["params"], ranks[1]["params"]):
        assert torch.equal(a, b) and torch.isfinite(a).all()
    for rank in ranks:
        assert rank["kfac"]["skipped_steps"] == 1 and rank["kfac"]["steps"] == STEPS - 1
        assert rank["rejected"] == 4  # the four blocks' statistics of the poisoned recording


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
