"""Recording the Fisher's statistics inside ``KFACOptimizer.record_curvature()``: the forward hooks' A statistics,
the output gradients' G statistics, and the free parameters' per-sample gradients, summed over the block's passes.
"""

from __future__ import annotations

import contextlib
import weakref
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor, nn

from sb3_kfac.kfac.layers import FreeParameterHelper, ModuleHelper

if TYPE_CHECKING:
    from sb3_kfac.kfac.optimizer import KFACOptimizer


@dataclass
class BlockStatistics:
    """One block's statistics from one recording: the means and the numbers of rows they average over.

    :param a: the A statistic, mean ā āᵀ over ``a_count`` rows (None for a free parameter, whose A is [1])
    :param a_count: rows behind ``a`` (samples, or samples × positions for a convolution)
    :param g: the G statistic, mean over ``g_count`` per-sample output-gradient outer products (or their diagonal)
    :param g_count: rows behind ``g``
    """

    a: Tensor | None
    a_count: int
    g: Tensor
    g_count: int


# statistics of one recording: block name -> its statistics
Statistics = dict[str, BlockStatistics]


class Accumulator:
    """Sums of one block's statistics over the passes of one ``record_curvature`` block."""

    def __init__(self) -> None:
        self.a_sum: Tensor | None = None
        self.a_rows = 0
        self.g_sum: Tensor | None = None
        self.g_samples = 0

    def add_a(self, stat: tuple[Tensor, int]) -> None:
        self.a_sum = stat[0] if self.a_sum is None else self.a_sum + stat[0]
        self.a_rows += stat[1]

    def add_g(self, stat: tuple[Tensor, int]) -> None:
        self.g_sum = stat[0] if self.g_sum is None else self.g_sum + stat[0]
        self.g_samples += stat[1]


class CurvatureRecorder:
    """Handle yielded by :meth:`KFACOptimizer.record_curvature`.

    A backward pass of the (batch-mean) Fisher loss in the block records every Linear and Conv2d layer:
    :meth:`backward` does it without computing parameter gradients (``.grad`` is left alone), and a plain
    ``fisher_loss.backward()`` works too. Free parameters need per-sample gradients, in one of three ways,
    cheapest first:

    * :meth:`per_sample`: use the returned ``(B, *shape)`` view of the parameter in the forward pass instead of
      the parameter; its gradient rows are the per-sample gradients, at no extra cost;
    * :meth:`add_per_sample_grads`: hand over per-sample gradients you computed;
    * :meth:`backward_per_sample`: give the per-sample losses; a vectorized backward pass over the batch
      (B rows of the graph between the losses and the free parameters: quadratic in B) finds them.
    """

    def __init__(self, optimizer: KFACOptimizer) -> None:
        self._optimizer = optimizer
        self.accumulators: dict[str, Accumulator] = {}
        self.paused = False  # True during the vectorized per-sample pass, whose gradients are not the G statistic
        self.targets: list[Tensor] = []  # recorded outputs and per-sample views: what backward() differentiates
        self.per_sample_params: list[nn.Parameter] = []  # free parameters that entered through per_sample()
        self.discarded = False

    def discard(self) -> None:
        """Leave this block's statistics out of the running averages: the step they were recorded for will not be
        taken (PPO's ``target_kl`` stop). In data-parallel training every process must discard alike."""
        self.discarded = True

    @property
    def active(self) -> bool:
        return self._optimizer._recorder is self and not self.paused

    @contextlib.contextmanager
    def pause(self) -> Iterator[None]:
        """Record nothing inside, neither A rows from forward passes nor G rows from backward passes: for work
        inside the block that is not the Fisher loss's (a training loss that runs the model again)."""
        before, self.paused = self.paused, True
        try:
            yield
        finally:
            self.paused = before

    def accumulator(self, name: str) -> Accumulator:
        return self.accumulators.setdefault(name, Accumulator())

    def _free_helper(self, param: nn.Parameter, caller: str) -> FreeParameterHelper:
        for helper in self._optimizer.registration.free_helpers:
            if helper.params[0] is param:
                return helper
        raise ValueError(
            f"{caller}: got a parameter that is not a free parameter of this optimizer "
            f"(free parameters: {[h.name for h in self._optimizer.registration.free_helpers]})"
        )

    def per_sample(self, param: nn.Parameter, batch_size: int) -> Tensor:
        """A ``(batch_size, *param.shape)`` view of a free parameter whose gradient is recorded per sample.

        Use it where the parameter enters the per-sample computation (it must broadcast there, as a
        state-independent ``log_std`` does). With a batch-mean Fisher loss, row i of its gradient is
        (1/B)·∂ℓᵢ/∂θ, so the per-sample gradients come out of the ordinary backward pass.
        """
        helper = self._free_helper(param, "per_sample")
        expanded = param.expand(batch_size, *param.shape)
        if expanded.requires_grad:

            def hook(grad: Tensor) -> None:
                if self.active:  # statistics of detached tensors build no graph: no no_grad() needed
                    self.accumulator(helper.name).add_g(helper.g_statistic(grad.detach() * grad.shape[0]))

            expanded.register_hook(hook)
            self.targets.append(expanded)
            self.per_sample_params.append(param)
        return expanded

    def add_per_sample_grads(self, grads: Mapping[nn.Parameter, Tensor]) -> None:
        """Record free-parameter curvature from per-sample gradients of shape ``(B, *param.shape)``.

        :param grads: per-sample gradients of the per-sample Fisher losses ℓᵢ (not of their mean)
        """
        for param, grad in grads.items():
            helper = self._free_helper(param, "add_per_sample_grads")
            if grad.shape[1:] != param.shape:
                raise ValueError(
                    f"add_per_sample_grads: gradients for '{helper.name}' must have shape (B, {tuple(param.shape)}), "
                    f"got {tuple(grad.shape)}"
                )
            self.accumulator(helper.name).add_g(helper.g_statistic(grad.detach()))

    def backward(self, loss: Tensor, retain_graph: bool | None = None) -> None:
        """Backward the batch-mean Fisher loss to the recorded layers' outputs and per-sample views only.

        The factors are recorded as by ``loss.backward()``, but no parameter gradient is computed: that
        saves the weight-gradient products and leaves ``.grad`` for the training loss.

        :param loss: the batch-mean Fisher loss (a scalar)
        :param retain_graph: keep the graph for the training loss's backward (default: False)
        """
        if not self.targets:
            raise RuntimeError("CurvatureRecorder.backward: no registered layer ran a forward pass in this block")
        torch.autograd.grad(loss, self.targets, retain_graph=bool(retain_graph), allow_unused=True)

    def backward_per_sample(
        self, losses: Tensor, retain_graph: bool | None = None, params: Sequence[nn.Parameter] | None = None
    ) -> None:
        """Backward the mean of per-sample Fisher losses and record the free parameters' exact blocks.

        The free parameters' per-sample gradients come from one vectorized (``is_grads_batched``) backward
        pass restricted to the graph between the losses and those parameters; its cost grows with B², so
        prefer :meth:`per_sample` where the parameter broadcasts over the batch. Like :meth:`backward`, it
        leaves ``.grad`` alone.

        :param losses: per-sample Fisher losses ℓᵢ, shape (B,)
        :param retain_graph: keep the graph for the training loss's backward (default: False)
        :param params: the free parameters to record this way (default: all of them); the others must come
            through :meth:`per_sample` views or :meth:`add_per_sample_grads`
        """
        if losses.dim() != 1:
            raise ValueError(f"backward_per_sample: losses must have shape (B,), got {tuple(losses.shape)}")
        free = [h.params[0] for h in self._optimizer.registration.free_helpers] if params is None else list(params)
        for param in free:
            self._free_helper(param, "backward_per_sample")
        if free:
            eye = torch.eye(losses.shape[0], device=losses.device, dtype=losses.dtype)
            with self.pause():
                grads = torch.autograd.grad(
                    losses, free, grad_outputs=eye, is_grads_batched=True, retain_graph=True, allow_unused=True
                )
            self.add_per_sample_grads({p: g for p, g in zip(free, grads) if g is not None})
        if self.targets:
            self.backward(losses.mean(), retain_graph=retain_graph)


class ForwardHook:
    """The forward hook on a registered module inside a ``record_curvature()`` block: its helper, and its optimizer
    held weakly.

    A model copied or pickled inside a block gets a hook that does nothing: its modules are not the ones the optimizer
    preconditions, so they must not feed its factors (and the optimizer must not be copied with them).
    """

    def __init__(self, optimizer: KFACOptimizer | None, helper: ModuleHelper | None) -> None:
        self._optimizer = None if optimizer is None else weakref.ref(optimizer)
        self._helper = helper

    def __call__(self, module: nn.Module, inputs: tuple[Any, ...], output: Tensor) -> None:
        optimizer = None if self._optimizer is None else self._optimizer()
        if optimizer is not None and self._helper is not None:
            optimizer._forward_hook(self._helper, inputs, output)

    def __deepcopy__(self, memo: dict[int, Any]) -> ForwardHook:
        return ForwardHook(None, None)

    def __reduce__(self) -> tuple[type, tuple[None, None]]:
        return (ForwardHook, (None, None))
