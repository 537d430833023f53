"""Data-parallel K-FAC over ``torch.distributed``: what the processes of one optimizer exchange.

Every process holds the whole model and its own samples (decentralized data parallelism, as DD-PPO: no
parameter server). For the processes to take identical steps they must agree on three things:

- **the gradients**: :func:`all_reduce_gradients` averages them, weighted by each process's sample count,
  before ``step()`` (the caller's part, as with DDP);
- **the curvature statistics**: ``record_curvature()`` hands its statistics to
  :meth:`DataParallel.average_statistics`, which averages every block over all processes weighted by the rows
  behind it, in the registration's fixed block order (so that the collectives always match), before they enter
  the running averages; the factors then stay identical everywhere;
- **the eigendecompositions**: :meth:`DataParallel.decompose` gives each dense factor to one process, by cost
  (its side cubed, largest first, to the least loaded process, as kfac-pytorch assigns them), and broadcasts
  the result; ``decompose="everywhere"`` has every process decompose every factor instead (no communication,
  the work repeated).

Every collective runs on the optimizer's process group, whose timeout (``init_process_group(timeout=...)``)
bounds how long the others wait for a process that died or hangs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import torch
import torch.distributed as dist
from torch import Tensor, nn

from sb3_kfac.kfac.factors import Factor
from sb3_kfac.kfac.optimizer import BlockStatistics, Statistics

DECOMPOSE = ("assigned", "everywhere")


class DataParallel:
    """The collectives of one :class:`~sb3_kfac.kfac.KFACOptimizer` over the processes of a group.

    :param group: the process group (None: the default group, which must be initialized)
    :param decompose: ``"assigned"`` (each dense factor decomposed by one process and broadcast) or
        ``"everywhere"`` (every process decomposes every factor)
    """

    def __init__(self, group: dist.ProcessGroup | None = None, decompose: str = "assigned") -> None:
        if decompose not in DECOMPOSE:
            raise ValueError(f"DataParallel: invalid decompose={decompose!r}; allowed: one of {DECOMPOSE}")
        if not dist.is_available() or not dist.is_initialized():
            raise RuntimeError(
                "DataParallel: torch.distributed is not initialized; call torch.distributed.init_process_group() "
                "first (torchrun sets its environment)"
            )
        self.group = group
        self.decompose_mode = decompose
        self.rank = dist.get_rank(group)
        self.world_size = dist.get_world_size(group)

    # ------------------------------------------------------------------------------------------- statistics

    def average_statistics(self, stats: Statistics, factors: Mapping[str, tuple[Factor, Factor]]) -> Statistics:
        """Every block's statistics averaged over all processes, each weighted by the rows behind it.

        One all-reduce of the sums and counts of every block of ``factors``, in its order; a block that a
        process did not record enters with count 0, and a block that no process recorded stays out.
        """
        pieces: list[Tensor] = []
        layout: list[tuple[str, tuple[int, ...] | None, tuple[int, ...]]] = []
        reference = next(iter(stats.values())).g if stats else None
        device = reference.device if reference is not None else _group_device(self.group)
        # in the statistics' own precision: a sum over a few processes loses nothing that matters, and the
        # bytes sent are those of the factors (docs/distributed.md counts them)
        dtype = reference.dtype if reference is not None else torch.get_default_dtype()
        for name, (a_factor, g_factor) in factors.items():
            a_shape: tuple[int, ...] | None = None if a_factor.dim == 1 else (a_factor.dim, a_factor.dim)
            g_shape: tuple[int, ...] = (g_factor.dim,) if g_factor.diagonal else (g_factor.dim, g_factor.dim)
            layout.append((name, a_shape, g_shape))
            block = stats.get(name)
            for shape, value, count in (
                (a_shape, None if block is None else block.a, 0 if block is None else block.a_count),
                (g_shape, None if block is None else block.g, 0 if block is None else block.g_count),
            ):
                if shape is None:
                    continue
                total = torch.zeros(shape, dtype=dtype, device=device) if value is None else value * count
                pieces += [total.reshape(-1), torch.tensor([float(count)], dtype=dtype, device=device)]
        buffer = torch.cat(pieces)
        dist.all_reduce(buffer, op=dist.ReduceOp.SUM, group=self.group)
        averaged: Statistics = {}
        offset = 0
        for name, a_shape, g_shape in layout:
            means: list[Tensor | None] = []
            counts: list[int] = []
            for side in (a_shape, g_shape):
                if side is None:
                    means.append(None)
                    counts.append(0)
                    continue
                size = _numel(side)
                summed, rows = buffer[offset : offset + size], int(buffer[offset + size].item())
                offset += size + 1
                means.append((summed / rows).reshape(side) if rows > 0 else None)
                counts.append(rows)
            if means[1] is not None:
                averaged[name] = BlockStatistics(means[0], counts[0], means[1], counts[1])
        return averaged

    # ------------------------------------------------------------------------------------ eigendecompositions

    def decompose(self, due: Sequence[tuple[str, Factor]]) -> list[bool]:
        """Refresh the eigendecompositions of ``due`` (the same list, in the same order, on every process).

        Returns, for each, whether it succeeded; a factor whose decomposition failed keeps its last good one on
        every process (the processes hold the same one).
        """
        if self.decompose_mode == "everywhere" or self.world_size == 1:
            return [factor.decompose() for _, factor in due]
        results = [False] * len(due)
        dense = [i for i, (_, factor) in enumerate(due) if not factor.diagonal]
        for i, (_, factor) in enumerate(due):
            if factor.diagonal:  # its eigenvalues are its diagonal: cheaper to take than to send
                results[i] = factor.decompose()
        owners = assign([due[i][1].dim for i in dense], self.world_size)
        for i, owner in zip(dense, owners):
            if owner == self.rank:
                results[i] = due[i][1].decompose()
        for source in range(self.world_size):
            mine = [i for i, owner in zip(dense, owners) if owner == source]
            if not mine:
                continue
            factors = [due[i][1] for i in mine]
            reference = factors[0].value
            assert reference is not None  # a due factor has a value
            if source == self.rank:
                buffer = torch.cat(
                    [torch.tensor([float(results[i]) for i in mine], dtype=reference.dtype, device=reference.device)]
                    + [_decomposition(f) for f in factors]
                )
            else:
                size = len(mine) + sum(f.dim + f.dim * f.dim for f in factors)
                buffer = torch.empty(size, dtype=reference.dtype, device=reference.device)
            dist.broadcast(buffer, src=dist.get_global_rank(self.group, source) if self.group else source, group=self.group)
            flags, offset = buffer[: len(mine)].tolist(), len(mine)
            for i, factor, ok in zip(mine, factors, flags):
                size = factor.dim + factor.dim * factor.dim
                if ok and source != self.rank:
                    chunk = buffer[offset : offset + size]
                    eigvecs = chunk[factor.dim :].reshape(factor.dim, factor.dim)
                    factor.set_decomposition(chunk[: factor.dim].clone(), eigvecs.clone())
                results[i] = bool(ok)
                offset += size
        return results


def assign(dims: Sequence[int], world_size: int) -> list[int]:
    """The process that decomposes each factor of side ``dims[i]``: largest first, each to the least loaded
    process (cost: side³; ties to the lowest rank), so that every process computes the same assignment."""
    loads = [0] * world_size
    owners = [0] * len(dims)
    for index in sorted(range(len(dims)), key=lambda i: (-dims[i], i)):
        owner = min(range(world_size), key=lambda r: (loads[r], r))
        owners[index] = owner
        loads[owner] += dims[index] ** 3
    return owners


def all_reduce_gradients(
    params: Iterable[nn.Parameter], samples: int | None = None, group: dist.ProcessGroup | None = None
) -> None:
    """Average the parameters' ``.grad`` over the processes of ``group``, in place, in one all-reduce.

    :param params: the parameters, in the same order on every process; a missing ``.grad`` counts as zero
        (and is set, so that every process steps the same parameters)
    :param samples: this process's number of samples, to weight its gradient by (None: equal weights); with
        per-process batch means, the result is then the mean gradient over all samples
    :param group: the process group (None: the default group)
    """
    params = [p for p in params if p.requires_grad]
    if not params:
        return
    for param in params:
        if param.grad is None:
            param.grad = torch.zeros_like(param)
    weight = 1.0 if samples is None else float(samples)
    device = params[0].device
    grads = [p.grad.reshape(-1) * weight for p in params if p.grad is not None]
    flat = torch.cat([*grads, torch.tensor([weight], dtype=grads[0].dtype, device=device)])
    dist.all_reduce(flat, op=dist.ReduceOp.SUM, group=group)
    total, offset = flat[-1], 0
    for param in params:
        size = param.numel()
        param.grad.copy_((flat[offset : offset + size] / total).reshape(param.shape))  # type: ignore[union-attr]
        offset += size


def _decomposition(factor: Factor) -> Tensor:
    """A factor's eigenvalues and eigenvectors as one flat tensor (zeros where it has none yet)."""
    reference = factor.value
    assert reference is not None
    if factor.eigvals is None or factor.eigvecs is None:
        return reference.new_zeros(factor.dim + factor.dim * factor.dim)
    return torch.cat([factor.eigvals.reshape(-1), factor.eigvecs.reshape(-1)]).to(reference.dtype)


def _numel(shape: tuple[int, ...]) -> int:
    size = 1
    for side in shape:
        size *= side
    return size


def _group_device(group: dist.ProcessGroup | None) -> torch.device:
    """Where a collective of ``group`` wants its tensors: the current GPU under NCCL, else the CPU."""
    if dist.get_backend(group) == dist.Backend.NCCL:
        return torch.device("cuda", torch.cuda.current_device())
    return torch.device("cpu")
