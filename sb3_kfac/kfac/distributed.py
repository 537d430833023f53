"""Data-parallel K-FAC over ``torch.distributed``: what the processes of one optimizer exchange.

Every process holds the whole model and its own samples (decentralized data parallelism, as DD-PPO: no
parameter server). For the processes to take identical steps they must start from the same parameters
(:meth:`DataParallel.broadcast_parameters`) and agree on three things:

- **the gradients**: :meth:`DataParallel.all_reduce_gradients` averages them, weighted by each process's sample
  count, before ``step()`` (the caller's part, as with DDP; the model is not wrapped in DDP);
- **the curvature statistics**: ``record_curvature()`` hands its statistics to
  :meth:`DataParallel.average_statistics`, which averages every block over all processes weighted by the rows
  behind it, in the registration's fixed block order (so that the collectives always match), before they enter
  the running averages; the factors then stay identical everywhere;
- **the eigendecompositions**: :meth:`DataParallel.decompose` gives each dense factor to one process, by cost
  (its side cubed, largest first, to the least loaded process, as kfac-pytorch assigns them), and broadcasts
  the result; ``decompose="everywhere"`` has every process decompose every factor instead (no communication,
  the work repeated).

Identical steps to the bit also need the same hardware, libraries and thread counts on every process. Every
collective runs on the group's timeout (``init_process_group(timeout=...)``), which bounds how long the others
wait for a process that died or hangs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import torch
import torch.distributed as dist
from torch import Tensor, nn

from sb3_kfac.kfac.factors import Factor
from sb3_kfac.kfac.recording import BlockStatistics, Statistics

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
        if self.rank < 0:
            raise ValueError("DataParallel: invalid group: this process is not one of its members")

    def __reduce__(self) -> tuple:
        raise TypeError("DataParallel holds a process group and cannot be pickled or copied; build one per process")

    # ------------------------------------------------------------------------------------------- agreement

    def broadcast_parameters(self, params: Iterable[nn.Parameter], src: int = 0) -> None:
        """Give every process the parameters of process ``src`` (of the group), as DDP does at its start; call it
        after building the model and after loading it on one process."""
        with torch.no_grad():
            for param in params:
                dist.broadcast(param.data, src=self._global(src), group=self.group)

    def all_reduce_gradients(self, params: Iterable[nn.Parameter], samples: int | None = None) -> None:
        """:func:`all_reduce_gradients` on this object's group."""
        all_reduce_gradients(params, samples, self.group)

    # ------------------------------------------------------------------------------------------- statistics

    def average_statistics(
        self,
        stats: Statistics,
        factors: Mapping[str, tuple[Factor, Factor]],
        device: torch.device,
        dtype: torch.dtype,
        step: int = 0,
    ) -> Statistics:
        """Every block's statistics averaged over all processes, each weighted by the rows behind it.

        The blocks of ``factors``, in its order: a block that a process did not record (or recorded on no
        samples) enters with count 0, and a block that no process recorded stays out. The counts, with the
        buffer's size and ``step`` as a check that the processes agree, go first, exactly (int64); then the sums,
        in ``dtype`` (at least float32) on ``device``, the optimizer's.

        :raises RuntimeError: when the processes' optimizers differ (their blocks or their step counts)
        """
        wire = torch.promote_types(dtype, torch.float32)
        layout = [(name, *_shapes(a, g)) for name, (a, g) in factors.items()]
        counts: list[int] = []
        for name, a_shape, _ in layout:
            block = stats.get(name)
            counts += [0 if block is None or a_shape is None else block.a_count, 0 if block is None else block.g_count]
        size = sum(_numel(a) if a is not None else 0 for _, a, _ in layout) + sum(_numel(g) for _, _, g in layout)
        check = torch.tensor([*counts, size, step, 1], dtype=torch.int64, device=device)
        dist.all_reduce(check, op=dist.ReduceOp.SUM, group=self.group)
        totals = check.tolist()
        if totals[-3:] != [self.world_size * size, self.world_size * step, self.world_size]:
            raise RuntimeError(
                "DataParallel: the processes' optimizers differ (their blocks, or their number of steps): build the "
                "same model and optimizer on every process, and load a checkpoint on every one"
            )
        pieces: list[Tensor] = []
        for (name, a_shape, g_shape), a_count, g_count in zip(layout, counts[0::2], counts[1::2]):
            block = stats.get(name)
            sides = [(g_shape, None if block is None else block.g, g_count)]
            if a_shape is not None:
                sides.insert(0, (a_shape, None if block is None else block.a, a_count))
            for shape, value, count in sides:
                # a process with no samples sends zeros, never 0 × its (undefined) mean
                if value is None or count == 0:
                    pieces.append(torch.zeros(_numel(shape), dtype=wire, device=device))
                else:
                    pieces.append((value.to(device=device, dtype=wire) * count).reshape(-1))
        buffer = torch.cat(pieces)
        dist.all_reduce(buffer, op=dist.ReduceOp.SUM, group=self.group)
        averaged: Statistics = {}
        offset = 0
        for (name, a_shape, g_shape), a_rows, g_rows in zip(layout, totals[0:-3:2], totals[1:-3:2]):
            means: list[Tensor | None] = []
            for side, rows in ((a_shape, a_rows), (g_shape, g_rows)):
                if side is None:
                    means.append(None)
                    continue
                summed = buffer[offset : offset + _numel(side)]
                offset += _numel(side)
                means.append((summed / rows).reshape(side).to(dtype) if rows > 0 else None)
            if means[1] is not None and (a_shape is None or means[0] is not None):
                averaged[name] = BlockStatistics(means[0], a_rows, means[1], g_rows)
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
            wire = reference.dtype
            if source == self.rank:
                flags = torch.tensor([float(results[i]) for i in mine], dtype=wire, device=reference.device)
                buffer = torch.cat([flags] + [_decomposition(f).to(wire) for f in factors])
            else:
                size = len(mine) + sum(f.dim + f.dim * f.dim for f in factors)
                buffer = torch.empty(size, dtype=wire, device=reference.device)
            dist.broadcast(buffer, src=self._global(source), group=self.group)
            offset = len(mine)
            for i, factor, ok in zip(mine, factors, buffer[: len(mine)].tolist()):
                size = factor.dim + factor.dim * factor.dim
                if ok and source != self.rank:
                    chunk = buffer[offset : offset + size].to(factor.value.dtype)  # type: ignore[union-attr]
                    eigvecs = chunk[factor.dim :].reshape(factor.dim, factor.dim)
                    factor.set_decomposition(chunk[: factor.dim].clone(), eigvecs.clone())
                results[i] = bool(ok)
                offset += size
        return results

    def _global(self, rank: int) -> int:
        return rank if self.group is None else dist.get_global_rank(self.group, rank)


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

    A parameter that has a gradient on some process gets the average (a process without one counts as zero);
    one that has none anywhere keeps none, as in one process.

    :param params: the parameters, in the same order on every process
    :param samples: this process's number of samples, to weight its gradient by (None: equal weights); with
        per-process batch means, the result is then the mean gradient over all samples. A process with 0
        samples contributes nothing.
    :param group: the process group (None: the default group)
    """
    params = [p for p in params if p.requires_grad]
    if not params:
        return
    weight = 1.0 if samples is None else float(samples)
    reference = params[0]
    wire = torch.promote_types(reference.dtype, torch.float32)
    pieces = []
    for param in params:
        grad = param.grad if weight > 0 else None  # a process with no samples contributes nothing
        if grad is None:
            pieces.append(torch.zeros(param.numel() + 1, dtype=wire, device=reference.device))
        else:
            pieces += [grad.reshape(-1).to(wire) * weight, torch.ones(1, dtype=wire, device=reference.device)]
    pieces.append(torch.tensor([weight], dtype=wire, device=reference.device))
    flat = torch.cat(pieces)
    dist.all_reduce(flat, op=dist.ReduceOp.SUM, group=group)
    total = float(flat[-1])
    offset = 0
    for param in params:
        size = param.numel()
        summed, anywhere = flat[offset : offset + size], bool(flat[offset + size] > 0)
        offset += size + 1
        if not anywhere or total <= 0:
            param.grad = None
        elif param.grad is None:
            param.grad = (summed / total).reshape(param.shape).to(param.dtype)
        else:
            param.grad.copy_((summed / total).reshape(param.shape))


def _shapes(a: Factor, g: Factor) -> tuple[tuple[int, ...] | None, tuple[int, ...]]:
    """The shapes of a block's A and G statistics (None: a free parameter's A, which is [1] and not recorded)."""
    a_shape = None if a.fixed else (a.dim, a.dim)
    return a_shape, ((g.dim,) if g.diagonal else (g.dim, g.dim))


def _decomposition(factor: Factor) -> Tensor:
    """A factor's eigenvalues and eigenvectors as one flat tensor (zeros where it has none yet)."""
    reference = factor.value
    assert reference is not None
    if factor.eigvals is None or factor.eigvecs is None:
        return reference.new_zeros(factor.dim + factor.dim * factor.dim)
    return torch.cat([factor.eigvals.reshape(-1), factor.eigvecs.reshape(-1)])


def _numel(shape: tuple[int, ...]) -> int:
    size = 1
    for side in shape:
        size *= side
    return size
