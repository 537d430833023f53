"""``eigh_async``: the factors' eigendecompositions in a background thread, off the step's critical path, and what
a state dict saves of those in flight."""

from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import torch
from torch import Tensor

from sb3_kfac.kfac.factors import Factor

logger = logging.getLogger("sb3_kfac.kfac.optimizer")  # the optimizer's logger: its warnings are the optimizer's

Decompositions = dict[tuple[str, int], tuple[Tensor, Tensor | None] | None]  # (block, 0 = A / 1 = G) -> result


class BackgroundDecompositions:
    """Eigendecompositions of snapshots of the factors, computed in a background thread between two refreshes.

    ``submit`` hands over copies of the factor values due at one refresh; ``take`` waits for their
    decompositions at the next. Only copies cross the thread boundary, and the results are installed by the
    caller's thread, so what a step uses depends on the step count alone, never on the timing of the thread.
    """

    def __init__(self, results: Decompositions | None = None) -> None:
        self._executor: ThreadPoolExecutor | None = None
        self._pending: tuple[Future[Decompositions], list[tuple[str, int]]] | None = None
        self._results = results

    def submit(self, jobs: list[tuple[tuple[str, int], Factor, Tensor]]) -> None:
        """Decompose ``jobs`` ((block, side), factor, a copy of its value) in the thread, each in the precision its
        factor has now."""
        self.take()  # at most one batch in flight
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="kfac-eigh")
        work = [(key, factor, value, factor.eigh_dtype) for key, factor, value in jobs]
        future = self._executor.submit(lambda: {key: f.decomposition_of(v, dtype) for key, f, v, dtype in work})
        self._pending = (future, [key for key, *_ in jobs])

    def take(self) -> Decompositions | None:
        """The results of the last ``submit`` (waiting for them), once; None if there are none. An error in the
        thread counts as a failed decomposition of each of its factors, which keep their last good one."""
        if self._pending is not None:
            (future, keys), self._pending = self._pending, None
            try:
                self._results = future.result()
            except Exception:  # the thread's error must not stop every later step and save
                logger.exception("KFACOptimizer: the background eigendecompositions failed")
                self._results = dict.fromkeys(keys)
        results, self._results = self._results, None
        return results

    def close(self) -> None:
        """Drop what is in flight and let the thread go."""
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
        self._executor, self._pending, self._results = None, None, None

    def peek(self) -> Decompositions | None:
        """The results of the last ``submit`` (waiting for them), kept for ``take``: what a state dict saves."""
        self._results = self.take()
        return self._results


_SIDES = ("A", "G")


def pending_state(results: Decompositions | None) -> dict[str, dict[str, Any]] | None:
    """Decompositions in flight as a state-dict entry: block -> side -> [eigenvalues, eigenvectors] or None."""
    if results is None:
        return None
    state: dict[str, dict[str, Any]] = {}
    for (name, which), result in results.items():
        state.setdefault(name, {})[_SIDES[which]] = None if result is None else list(result)
    return state


def pending_from_state(
    state: dict[str, dict[str, Any]] | None, places: dict[str, tuple[torch.device, torch.dtype]]
) -> Decompositions | None:
    """The inverse of :func:`pending_state`, each block's tensors on its parameters' device and dtype."""
    if state is None:
        return None

    def moved(name: str, tensor: Tensor | None) -> Tensor | None:
        device, dtype = places[name]
        return None if tensor is None else tensor.to(device=device, dtype=dtype).clone()

    return {
        (name, _SIDES.index(side)): None if result is None else (moved(name, result[0]), moved(name, result[1]))  # type: ignore[misc]
        for name, sides in state.items()
        for side, result in sides.items()
    }
