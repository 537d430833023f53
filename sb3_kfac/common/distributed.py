"""Data-parallel training of SB3's loop over ``torch.distributed``: what PPOKFAC, ACKTR and PPOSGD exchange.

Every process (a *rank*) runs the algorithm's ``learn()`` with its own environments, seeded ``seed + rank``, and
collects ``n_steps × n_envs`` samples per update; every update uses the samples of all ranks (decentralized
data parallelism, as DD-PPO: no parameter server). For the ranks to stay identical after every update they
agree on:

- the parameters at the start (broadcast from rank 0);
- the gradients, averaged over ranks weighted by their samples before every step (the actor's, the critic's);
- the K-FAC statistics and eigendecompositions (:class:`~sb3_kfac.kfac.distributed.DataParallel`);
- the advantage normalization over the global batch (PPOKFAC, ACKTR; PPOSGD normalizes each rank's minibatch,
  as SB3's PPO does, and DD-PPO with it);
- the update's KL (averaged before ``KLAdaptiveLR`` reads it, and before PPOKFAC's ``target_kl`` test);
- VecNormalize's running statistics, merged after every rollout as one process holding every rank's samples
  would have them (:class:`SyncVecNormalize`).

Rank 0 alone logs; saving and evaluating are the caller's to do on rank 0 (``Distributed.is_main``). Every
collective runs on the process group's timeout, so a rank that died or hangs makes the others fail with an error
instead of waiting forever.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize
from torch import Tensor, nn

from sb3_kfac.kfac.distributed import DECOMPOSE, DataParallel, all_reduce_gradients

# torchrun's environment: a process started by it has all of these
TORCHRUN_VARIABLES = ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT")
DEFAULT_TIMEOUT_S = 1800.0


def init_process_group(timeout_s: float = DEFAULT_TIMEOUT_S, backend: str | None = None) -> None:
    """Initialize torch.distributed's default process group from torchrun's environment, unless it is already.

    :param timeout_s: how long a collective waits for the other ranks before failing (seconds, > 0)
    :param backend: torch.distributed's backend (None: ``"cpu:gloo,cuda:nccl"`` where CUDA is available, each rank on
        the GPU of its ``LOCAL_RANK``; else ``"gloo"``)
    """
    if not (isinstance(timeout_s, (int, float)) and np.isfinite(timeout_s) and timeout_s > 0):
        raise ValueError(f"init_process_group: invalid timeout_s={timeout_s!r}; allowed: a finite number of seconds > 0")
    if dist.is_initialized():
        return
    missing = [name for name in TORCHRUN_VARIABLES if name not in os.environ]
    if missing:
        raise RuntimeError(
            f"distributed training needs a process group: start the script with torchrun (its environment lacks "
            f"{', '.join(missing)}), or call torch.distributed.init_process_group() before building the algorithm"
        )
    if torch.cuda.is_available():
        # one GPU per process: SB3's device "auto" is then this rank's GPU
        torch.cuda.set_device(int(os.environ["LOCAL_RANK"]))
    # NCCL for CUDA tensors, gloo for the CPU tensors of SB3's loop (advantage moments, KL, VecNormalize)
    backend = backend or ("cpu:gloo,cuda:nccl" if torch.cuda.is_available() else "gloo")
    dist.init_process_group(backend=backend, timeout=datetime.timedelta(seconds=timeout_s))


class Distributed:
    """The process group an algorithm trains on, and the collectives of SB3's loop.

    ``PPOKFAC(..., distributed=True)`` builds one on the default group (initialized from torchrun's environment
    if needed); pass an instance for another group or setting.

    :param group: the process group (None: the default group)
    :param decompose: the K-FAC factors' eigendecompositions: ``"assigned"`` (each on one rank, broadcast) or
        ``"everywhere"`` (every rank decomposes every factor)
    :param timeout_s: the timeout of the default group, where this call initializes it
    """

    def __init__(
        self, group: dist.ProcessGroup | None = None, decompose: str = "assigned", timeout_s: float = DEFAULT_TIMEOUT_S
    ) -> None:
        if decompose not in DECOMPOSE:
            raise ValueError(f"Distributed: invalid decompose={decompose!r}; allowed: one of {DECOMPOSE}")
        if group is None:
            init_process_group(timeout_s)
        elif not dist.is_initialized():
            raise RuntimeError("Distributed: a group was given but torch.distributed is not initialized")
        self.group = group
        self.decompose = decompose
        self.rank = dist.get_rank(group)
        self.world_size = dist.get_world_size(group)

    def __reduce__(self) -> tuple:
        raise TypeError("Distributed holds a process group and is not saved with a model; pass distributed= again")

    @property
    def is_main(self) -> bool:
        """Whether this process is rank 0: the one that logs, evaluates and saves."""
        return self.rank == 0

    def data_parallel(self) -> DataParallel:
        """The K-FAC optimizer's collectives on this group."""
        return DataParallel(self.group, self.decompose)

    def sum(self, values: Sequence[float]) -> list[float]:
        """Each of ``values`` summed over the ranks, in one float64 all-reduce."""
        flat = torch.tensor(list(values), dtype=torch.float64)
        dist.all_reduce(flat, op=dist.ReduceOp.SUM, group=self.group)
        return flat.tolist()

    def mean(self, value: float, weight: float) -> float:
        """The mean of ``value`` over the ranks, each weighted by its ``weight`` (its samples)."""
        total, weights = self.sum([value * weight, weight])
        return total / weights

    def normalize(self, values: Tensor) -> Tensor:
        """``values`` standardized by the mean and (Bessel-corrected) standard deviation of every rank's values,
        as ``(x - x.mean()) / (x.std() + 1e-8)`` on their union."""
        detached = values.detach().double()
        n, total, squares = self.sum([float(len(detached)), float(detached.sum()), float((detached**2).sum())])
        mean = total / n
        variance = max(squares - n * mean * mean, 0.0) / max(n - 1, 1.0)
        return (values - mean) / (variance**0.5 + 1e-8)

    def average_gradients(self, params: Iterable[nn.Parameter], samples: int) -> None:
        """Average the parameters' gradients over the ranks, weighted by ``samples``."""
        all_reduce_gradients(params, samples, self.group)

    def broadcast_parameters(self, module: nn.Module) -> None:
        """Give every rank the parameters (and buffers) of rank 0."""
        with torch.no_grad():
            for tensor in [*module.parameters(), *module.buffers()]:
                dist.broadcast(tensor.data, src=self._global(0), group=self.group)

    def all_gather(self, tensor: Tensor) -> list[Tensor]:
        """Every rank's ``tensor`` (of the same shape everywhere), in rank order."""
        gathered = [torch.empty_like(tensor) for _ in range(self.world_size)]
        dist.all_gather(gathered, tensor, group=self.group)
        return gathered

    def _global(self, rank: int) -> int:
        return rank if self.group is None else dist.get_global_rank(self.group, rank)


def resolve(algorithm: str, distributed: Any) -> Distributed | None:
    """The ``distributed`` argument of an algorithm as a :class:`Distributed` (False, None: one process)."""
    if distributed is None or distributed is False:
        return None
    if distributed is True:
        return Distributed()
    if isinstance(distributed, Distributed):
        return distributed
    raise ValueError(
        f"{algorithm}: invalid distributed={distributed!r}; allowed: False (one process), True (the default process "
        "group, from torchrun's environment) or a sb3_kfac.common.distributed.Distributed"
    )


def rank_seed(seed: int | None, distributed: Distributed | None, n_envs: int) -> int | None:
    """The seed of this rank: ``seed + rank × n_envs``; SB3 seeds environment i of a VecEnv with its seed + i, so
    that every environment of every rank gets a seed of its own."""
    return seed if seed is None or distributed is None else seed + distributed.rank * n_envs


def prepare_learn(model: BaseAlgorithm, distributed: Distributed | None) -> SyncVecNormalize | None:
    """What ``learn()`` needs on the ranks, before SB3's ``_setup_learn`` (which resets the environment and would
    make a TensorBoard folder on every rank): ranks other than 0 get a logger that writes nothing (rank 0 logs for
    all); the callback that merges ``model``'s VecNormalize statistics, built before the reset (None: nothing to
    merge)."""
    if distributed is None:
        return None
    if not distributed.is_main:
        model.tensorboard_log = None
        model.set_logger(configure(folder=None, format_strings=[]))
    venv = model.get_vec_normalize_env()
    return None if venv is None else SyncVecNormalize(distributed, venv)


class SyncVecNormalize(BaseCallback):
    """Merge VecNormalize's running statistics over the ranks after every rollout.

    Every rank starts from the same statistics S₀ and updates them with its own samples. At a rollout's end each
    rank's batch moments (count, mean, M2) are recovered from its statistics and S₀ (Chan et al.'s pairwise update
    is exact, so this is what its samples gave), gathered from every rank, and combined with S₀ in rank order:
    the statistics of one process that saw every rank's samples, and the next S₀. Built before ``learn()``
    resets the environment, so that the first observations count on every rank as well.

    :param distributed: the ranks
    :param venv: the model's VecNormalize
    """

    def __init__(self, distributed: Distributed, venv: VecNormalize) -> None:
        super().__init__()
        self.distributed = distributed
        self.venv = venv
        self._start = self._snapshot()

    def _statistics(self) -> list[Any]:
        env = self.venv
        if not env.training:
            return []
        watched = []
        if env.norm_obs:
            watched += list(env.obs_rms.values()) if isinstance(env.obs_rms, dict) else [env.obs_rms]
        # VecNormalize updates the returns' statistics in training whether or not it normalizes the rewards
        return [*watched, env.ret_rms]

    def _snapshot(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        return [(rms.mean.copy(), rms.var.copy(), float(rms.count)) for rms in self._statistics()]

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        watched = self._statistics()
        if len(watched) != len(self._start):  # VecNormalize's training switched on or off (on every rank alike)
            self._start = self._snapshot()
            return
        for rms, (mean0, var0, count0) in zip(watched, self._start):
            n = float(rms.count) - count0
            if n > 0:
                batch_mean = mean0 + (rms.mean - mean0) * float(rms.count) / n
                batch_m2 = rms.var * float(rms.count) - var0 * count0 - (batch_mean - mean0) ** 2 * count0 * n / rms.count
            else:
                batch_mean, batch_m2 = np.zeros_like(mean0), np.zeros_like(mean0)
            local = torch.from_numpy(np.concatenate([[n], np.ravel(batch_mean), np.ravel(batch_m2)]).astype(np.float64))
            mean, m2, count = mean0.astype(np.float64), var0.astype(np.float64) * count0, count0
            size = mean0.size
            for moments in self.distributed.all_gather(local):
                values = moments.numpy()
                b_count, b_mean, b_m2 = values[0], values[1 : 1 + size].reshape(mean0.shape), values[1 + size :]
                if b_count <= 0:
                    continue
                total = count + b_count
                delta = b_mean - mean
                mean = mean + delta * b_count / total
                m2 = m2 + b_m2.reshape(mean0.shape) + delta**2 * count * b_count / total
                count = total
            rms.mean, rms.var, rms.count = mean, m2 / count, count
        self._start = self._snapshot()


class GradientAverager:
    """Average the gradients of ``params`` over the ranks at the end of every backward pass, before the caller
    clips them, as DDP does; for SB3's own training loops (PPOSGD's), which call ``backward()``, clip and step.

    The gradients are averaged in one all-reduce once every parameter has its gradient of the pass. Where a pass
    leaves some parameter without one (a custom policy's unused head), the optimizer's step averages them first
    instead: every rank runs the same graph, so every rank takes the same path.

    :param params: the parameters, in the same order on every rank
    :param optimizer: the optimizer that steps them
    :param distributed: the ranks
    """

    def __init__(self, params: Iterable[nn.Parameter], optimizer: torch.optim.Optimizer, distributed: Distributed) -> None:
        self.params = [p for p in params if p.requires_grad]
        self.distributed = distributed
        self._arrived: set[int] = set()
        self._averaged = False
        self._handles = [p.register_post_accumulate_grad_hook(self._on_gradient) for p in self.params]
        self._handles.append(optimizer.register_step_pre_hook(self._before_step))

    def _on_gradient(self, param: Tensor) -> None:
        self._arrived.add(id(param))
        if len(self._arrived) == len(self.params):
            self._average()

    def _before_step(self, optimizer: torch.optim.Optimizer, args: Any, kwargs: Any) -> None:
        if not self._averaged:
            self._average()
        self._averaged = False

    def _average(self) -> None:
        self._arrived.clear()
        all_reduce_gradients(self.params, None, self.distributed.group)
        self._averaged = True

    def remove(self) -> None:
        """Stop averaging (the hooks are removed)."""
        for handle in self._handles:
            handle.remove()
