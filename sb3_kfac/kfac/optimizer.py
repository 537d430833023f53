"""KFACOptimizer: Kronecker-factored natural-gradient steps with a KL trust region.

The update, top to bottom (see ``docs/kfac.md`` for the conventions):

1. Inside ``with opt.record_curvature():`` the Fisher loss's forward and backward passes give, per layer,
   A = mean ā āᵀ and G = mean over samples of per-sample output-gradient outer products; free parameters
   get G from per-sample gradients. On leaving the block the new statistics enter running averages.
2. ``opt.step()`` refreshes the eigendecompositions every ``inv_update_freq`` steps, preconditions every
   block, V = (A ⊗ G + (λ + wd)I)⁻¹ (∇ + wd·θ), scales all of them by the trust-region factor
   ν = min(1, √(kl_clip / (lr² Σ⟨V, ∇⟩))), summed over this optimizer's blocks, and applies heavy-ball
   momentum: buf ← m·buf + (1−d)·ν·V, θ ← θ − lr·buf.

Recording (1) and stepping (2) are separate so that data-parallel training (``distributed``,
:mod:`sb3_kfac.kfac.distributed`) can average the statistics across processes, weighted by their sample counts,
before they enter the running averages, and spread the eigendecompositions over the processes.
"""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor, nn
from torch.optim import Optimizer

from sb3_kfac.kfac.background import BackgroundDecompositions, pending_from_state, pending_state
from sb3_kfac.kfac.factors import Factor, precondition
from sb3_kfac.kfac.layers import FreeParameterHelper, LayerHelper, ModuleHelper
from sb3_kfac.kfac.recording import BlockStatistics, CurvatureRecorder, ForwardHook, Statistics
from sb3_kfac.kfac.registration import register

if TYPE_CHECKING:
    from sb3_kfac.kfac.distributed import DataParallel

logger = logging.getLogger(__name__)

FREE_CURVATURES = ("exact", "damping")
WEIGHT_DECAY_MODES = ("gradient", "damping")


class KFACOptimizer(Optimizer):
    """Kronecker-factored approximate natural gradient (K-FAC) with a KL trust region.

    :param model: the module whose layers are hooked; ``nn.Linear`` and ``nn.Conv2d`` get Kronecker factors,
        every other parameter an exact per-sample Fisher block
    :param lr: learning rate η (≥ 0; 0, where a decaying schedule ends, leaves the parameters unchanged)
    :param momentum: heavy-ball momentum m in [0, 1): buf ← m·buf + (1−dampening)·ν·V, θ ← θ − η·buf
    :param stat_decay: running-average decay d in [0, 1) of the factors: S ← d·S + (1−d)·S_new
    :param damping: Tikhonov damping λ ≥ 0, exact in the eigenbasis: (A ⊗ G + λI)⁻¹
    :param kl_clip: trust-region size c > 0: the step is scaled by ν = min(1, √(c / (η² Σ⟨V, ∇⟩))), the sum
        over this optimizer's blocks only; None turns the scaling off
    :param weight_decay: L2 coefficient wd ≥ 0, added to the damping (so that the preconditioner sees the
        curvature of the regularized loss) and, with ``weight_decay_mode="gradient"``, wd·θ to the gradient
    :param inv_update_freq: refresh the eigendecompositions every this many steps (≥ 1)
    :param max_dense_dim: free parameters with more elements than this get a diagonal Fisher block (≥ 1)
    :param float32_eigh_dim: factors of this side or more are eigendecomposed in float32, in 0.5–0.7 of
        float64's time from a side of 256 on (``benchmarks/bench_eigh.py``); smaller ones in float64, where the
        time is small either way. None: every factor in float64. The preconditioned direction differs from
        float64's by about float32's precision times the damped factor's condition number: 3.3e-5 relative on
        a 300-input layer at damping 1e-2, where float32 statistics alone give 1.0e-5
        (``tests/test_optimizer_options.py``)
    :param eigh_async: compute the eigendecompositions in a background thread, off the critical path (as the
        ACKTR code's asynchronous K-FAC does): a refresh installs the decompositions of the factors as they were
        at the previous refresh and hands the current ones to the thread, so the eigenbases lag one refresh
        period (``inv_update_freq`` steps) behind the synchronous default. Deterministic: what a step uses
        depends on the step count, not on the thread's timing. It saves time where a core is free for the
        thread. ``state_dict()`` waits for the decompositions in flight and saves them. With ``distributed``, it
        requires ``DataParallel(decompose="everywhere")``
    :param params: the parameters this optimizer owns, all from ``model`` (default: every trainable one):
        two optimizers over disjoint parts of one model (an actor and a critic) each precondition, and
        trust-region-scale, their own blocks. A layer's weight and bias go together.
    :param dampening: dampening d in [0, 1) of the momentum buffer, which starts at 0: with
        ``dampening=momentum`` the steady-state step is η·ν·V (the lr·(1−m) convention of the TF K-FAC of the
        ACKTR code), with 0 (the default) it is η·ν·V / (1−m); without momentum it has no effect
    :param free_curvature: the Fisher block of free parameters (``log_std``, ...): ``"exact"`` (the
        per-sample Fisher) or ``"damping"`` (none: their step is the gradient over λ + wd, what the TF K-FAC
        of the ACKTR code gives a parameter that feeds no matrix product)
    :param free_damping: the damping λ_f ≥ 0 of the free parameters' blocks, in place of λ there: (F + λ_f + wd)⁻¹
        with ``free_curvature="exact"``, 1 / (λ_f + wd) with ``"damping"``, where it alone sets how far the free
        parameters move: a Gaussian's ``log σ`` has the exact block F = 2 per dimension, so λ_f = 0.2 steps it about
        10 times as far as its exact block, and λ_f = λ = 0.01 about 200 times. None (the default): λ
    :param weight_decay_mode: ``"gradient"`` adds wd·θ to the gradient and wd to the damping; ``"damping"``
        adds wd to the damping only (the ACKTR code's convention: no L2 term in the loss)
    :param distributed: data-parallel training over ``torch.distributed``
        (:class:`~sb3_kfac.kfac.distributed.DataParallel`): every process records its own samples and the
        statistics are averaged over all of them; the eigendecompositions are spread over the processes. Every
        process must then call ``record_curvature()`` and ``step()`` the same number of times, with the
        gradients already averaged (:func:`~sb3_kfac.kfac.distributed.all_reduce_gradients`). None: one process
    """

    def __init__(
        self,
        model: nn.Module,
        lr: float = 0.25,
        momentum: float = 0.9,
        stat_decay: float = 0.99,
        damping: float = 1e-2,
        kl_clip: float | None = 1e-3,
        weight_decay: float = 0.0,
        inv_update_freq: int = 10,
        max_dense_dim: int = 1024,
        float32_eigh_dim: int | None = 256,
        eigh_async: bool = False,
        params: Iterable[nn.Parameter] | None = None,
        dampening: float = 0.0,
        free_curvature: str = "exact",
        weight_decay_mode: str = "gradient",
        free_damping: float | None = None,
        distributed: DataParallel | None = None,
    ) -> None:
        if not isinstance(model, nn.Module):
            raise TypeError(f"KFACOptimizer needs the model (an nn.Module) to hook its layers, got {type(model).__name__}")
        _check("lr", lr, _finite(lr) and lr >= 0, "a finite float >= 0")
        _check("momentum", momentum, _finite(momentum) and 0 <= momentum < 1, "a float in [0, 1)")
        _check("stat_decay", stat_decay, _finite(stat_decay) and 0 <= stat_decay < 1, "a float in [0, 1)")
        _check("damping", damping, _finite(damping) and damping >= 0, "a finite float >= 0")
        _check("kl_clip", kl_clip, kl_clip is None or (_finite(kl_clip) and kl_clip > 0), "a finite float > 0 or None")
        _check("weight_decay", weight_decay, _finite(weight_decay) and weight_decay >= 0, "a finite float >= 0")
        _check("inv_update_freq", inv_update_freq, _integer(inv_update_freq) and inv_update_freq >= 1, "an int >= 1")
        _check("max_dense_dim", max_dense_dim, _integer(max_dense_dim) and max_dense_dim >= 1, "an int >= 1")
        _check(
            "float32_eigh_dim",
            float32_eigh_dim,
            float32_eigh_dim is None or (_integer(float32_eigh_dim) and float32_eigh_dim >= 1),
            "an int >= 1 or None",
        )
        _check("dampening", dampening, _finite(dampening) and 0 <= dampening < 1, "a float in [0, 1)")
        _check("free_curvature", free_curvature, free_curvature in FREE_CURVATURES, f"one of {FREE_CURVATURES}")
        _check("weight_decay_mode", weight_decay_mode, weight_decay_mode in WEIGHT_DECAY_MODES, f"one of {WEIGHT_DECAY_MODES}")
        _check(
            "free_damping",
            free_damping,
            free_damping is None or (_finite(free_damping) and free_damping >= 0),
            "a finite float >= 0 or None",
        )
        if free_curvature == "damping":
            name, value = ("damping", damping) if free_damping is None else ("free_damping", free_damping)
            _check(name, value, value + weight_decay > 0, "> 0 (or weight_decay > 0) with free_curvature='damping'")
        trainable = [p for p in model.parameters() if p.requires_grad]
        if params is None:
            owned = trainable
        else:
            owned = list(params)
            in_model = {id(p) for p in trainable}
            if not all(isinstance(p, torch.Tensor) and id(p) in in_model for p in owned):
                raise ValueError("KFACOptimizer: invalid params; allowed: trainable parameters of `model`")
            owned = list({id(p): p for p in owned}.values())
            if not owned:
                raise ValueError("KFACOptimizer: invalid params: empty; allowed: trainable parameters of `model`")
        if not owned:
            raise ValueError("KFACOptimizer: model has no trainable parameters (allowed: a model with at least one)")
        # Python numbers, whatever was given (NumPy's scalars): torch.load(weights_only=True) reads no others back
        defaults = dict(
            lr=float(lr),
            momentum=float(momentum),
            damping=float(damping),
            kl_clip=None if kl_clip is None else float(kl_clip),
            weight_decay=float(weight_decay),
            dampening=float(dampening),
            free_damping=None if free_damping is None else float(free_damping),
        )
        super().__init__(owned, defaults)
        self.stat_decay = float(stat_decay)
        self.inv_update_freq = int(inv_update_freq)
        self.free_curvature = free_curvature
        self.weight_decay_mode = weight_decay_mode
        self.registration = register(model, max_dense_dim, owned if params is not None else None)
        self.factors: dict[str, tuple[Factor, Factor]] = {}
        for helper in self.registration.helpers:
            param = helper.params[0]
            # a layer with one input (Linear(1, n, bias=False)) has a 1×1 A of its own, recorded like any other
            free = isinstance(helper, FreeParameterHelper)
            a = Factor.identity(param.device, param.dtype) if free else Factor(helper.a_dim)
            diagonal = isinstance(helper, FreeParameterHelper) and helper.diagonal
            self.factors[helper.name] = (a, Factor(helper.g_dim, diagonal=diagonal))
        self.float32_eigh_dim = None if float32_eigh_dim is None else int(float32_eigh_dim)
        self.distributed = distributed
        self._background = BackgroundDecompositions()
        self.eigh_async = eigh_async
        self.steps = 0
        self.skipped_steps = 0
        self.eigh_failures = 0
        self.rejected_statistics = 0
        self.last_trust_scale = 1.0  # ν of the last step, for logging
        # ½η²ν²Σ⟨V, ∇⟩ of the last step: the KL its quadratic model predicts for the clipped direction νV (before
        # dampening's 1 − d and the momentum buffer), for logging; NaN before the first step and after a skipped one
        self.last_predicted_kl = math.nan
        self.last_skip_reason: str | None = None  # why the last skipped step was skipped
        self._rejected_blocks: set[str] = set()  # blocks that had non-finite statistics rejected
        self._recorder: CurvatureRecorder | None = None

    @property
    def float32_eigh_dim(self) -> int | None:
        """Factors of this side or more are eigendecomposed in float32 (None: none are)."""
        return self._float32_eigh_dim

    @float32_eigh_dim.setter
    def float32_eigh_dim(self, value: int | None) -> None:
        self._float32_eigh_dim = value
        for factors in self.factors.values():
            for factor in factors:
                large = value is not None and factor.dim >= value
                factor.eigh_dtype = torch.float32 if large else torch.float64

    @property
    def eigh_async(self) -> bool:
        """Whether the eigendecompositions run in a background thread."""
        return self._eigh_async

    @eigh_async.setter
    def eigh_async(self, value: bool) -> None:
        _check("eigh_async", value, isinstance(value, bool), "True or False")
        if value and self.distributed is not None and self.distributed.decompose_mode != "everywhere":
            raise ValueError(
                "KFACOptimizer: invalid eigh_async=True with DataParallel(decompose="
                f"{self.distributed.decompose_mode!r}); allowed: DataParallel(decompose='everywhere'), or eigh_async=False"
            )
        if not value:  # what is in flight would be installed stale if it were switched on again
            self._background.close()
        self._eigh_async = value

    def add_param_group(self, param_group: dict[str, Any]) -> None:
        """torch's constructor adds the one group; another could not be stepped, since the blocks are registered at
        construction: a second :class:`KFACOptimizer` (``params``) covers other parameters.

        :param param_group: the group (torch's format)
        :raises ValueError: where the optimizer has its group already
        """
        if self.param_groups:
            raise ValueError(
                "KFACOptimizer: invalid add_param_group: its blocks are registered at construction for one parameter "
                "group; allowed: the constructor's `params` (a second KFACOptimizer over the other parameters)"
            )
        super().add_param_group(param_group)

    # ----------------------------------------------------------------------------------------------- recording

    @contextmanager
    def record_curvature(self) -> Iterator[CurvatureRecorder]:
        """Record Fisher statistics from the forward and backward passes run inside this block.

        Only passes inside the block touch the factors; on normal exit the block's statistics enter the
        running averages (one update per block, however many passes it held), unless the recorder's
        :meth:`~sb3_kfac.kfac.recording.CurvatureRecorder.discard` was called.
        """
        if self._recorder is not None:
            raise RuntimeError("KFACOptimizer.record_curvature() blocks cannot be nested")
        recorder = CurvatureRecorder(self)
        self._recorder = recorder
        # hooked only inside the block: outside it (the rollouts' forward passes) a hook would cost every module call
        handles = [h.module.register_forward_hook(ForwardHook(self, h)) for h in self.registration.module_helpers]
        try:
            yield recorder
        finally:
            for handle in handles:
                handle.remove()
            self._recorder = None
            # the outputs' hooks hold the recorder: dropping its references to them breaks the cycle, so the
            # graph is freed by reference counting when the caller lets go, not by a later garbage collection
            recorder.targets.clear()
        if recorder.discarded:
            return
        stats = self._statistics(recorder)
        if self.distributed is not None:
            reference = self.param_groups[0]["params"][0]
            stats = self.distributed.average_statistics(stats, self.factors, reference.device, reference.dtype, self.steps)
        self.merge_statistics(stats)

    def _forward_hook(self, helper: ModuleHelper, inputs: tuple[Any, ...], output: Tensor) -> None:
        recorder = self._recorder
        if recorder is None or recorder.paused or not torch.is_grad_enabled():
            return
        # statistics of detached tensors build no graph: no no_grad() context needed on this hot path
        recorder.accumulator(helper.name).add_a(helper.a_statistic(inputs[0].detach()))
        if output.requires_grad:
            output.register_hook(self._output_grad_hook(recorder, helper))
            recorder.targets.append(output)

    def _output_grad_hook(self, recorder: CurvatureRecorder, helper: ModuleHelper) -> Callable[[Tensor], None]:
        def hook(grad: Tensor) -> None:
            if recorder.active:  # a backward after the block has closed records nothing
                recorder.accumulator(helper.name).add_g(helper.g_statistic(grad.detach()))

        return hook

    def _statistics(self, recorder: CurvatureRecorder) -> Statistics:
        stats: Statistics = {}
        for name, acc in recorder.accumulators.items():
            # a forward without a backward gives no curvature, and an empty batch none either (not 0/0)
            if acc.g_sum is None or acc.g_samples == 0 or (acc.a_sum is not None and acc.a_rows == 0):
                continue
            a_new = None if acc.a_sum is None else acc.a_sum / acc.a_rows
            stats[name] = BlockStatistics(a_new, acc.a_rows, acc.g_sum / acc.g_samples, acc.g_samples)
        return stats

    def merge_statistics(self, stats: Statistics) -> None:
        """Fold one recording's statistics into the running averages.

        With ``distributed``, ``record_curvature()`` hands over the statistics averaged over every process.
        Non-finite statistics are rejected, counted in :attr:`rejected_statistics`, and leave the factors as
        they were.
        """
        if not stats:
            return
        finite = _all_finite([[t for t in (block.a, block.g) if t is not None] for block in stats.values()])
        for (name, block), ok in zip(stats.items(), finite):
            a_new, g_new = block.a, block.g
            if not ok:
                self.rejected_statistics += 1
                self._rejected_blocks.add(name)
                logger.warning("KFACOptimizer: non-finite curvature statistics for '%s' rejected", name)
                continue
            a, g = self.factors[name]
            if a_new is not None:
                a.update(a_new, self.stat_decay)
            g.update(g_new, self.stat_decay)

    # ---------------------------------------------------------------------------------------------- stepping

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> float | None:  # type: ignore[override]
        """One trust-region natural-gradient step on the parameters' ``.grad``.

        A non-finite gradient, or a step that would be non-finite, leaves every parameter untouched and is
        counted in :attr:`skipped_steps`.
        """
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        found = self._natural_gradient()
        if found is None:
            return loss
        blocks, directions, vg_sum = found
        group = self.param_groups[0]
        lr, kl_clip = group["lr"], group["kl_clip"]
        nu = 1.0
        if kl_clip is not None and vg_sum > 0 and lr > 0:  # lr = 0: the end of a schedule decayed to 0
            nu = min(1.0, math.sqrt(kl_clip / (lr**2 * vg_sum)))
        self.last_trust_scale = nu
        self.last_predicted_kl = 0.5 * lr**2 * nu**2 * vg_sum
        self._apply(blocks, directions, nu)
        if self.eigh_async and self.steps % self.inv_update_freq == 0:
            self._hand_over([h for h in blocks if not self._damping_only(h)])
        self.steps += 1
        return loss

    def _natural_gradient(self) -> tuple[list[LayerHelper], list[Tensor], float] | None:
        """The preconditioned direction V of every block with a gradient, and Σ⟨V, ∇⟩ over them; None where the step
        is skipped: no block has a gradient, or a skip, counted with its reason."""
        group = self.param_groups[0]
        weight_decay = group["weight_decay"]
        damping = group["damping"] + weight_decay
        free_damping = group.get("free_damping")  # a state dict saved before the setting existed has none
        free = damping if free_damping is None else free_damping + weight_decay
        gradient_decay = weight_decay if self.weight_decay_mode == "gradient" else 0.0

        blocks: list[tuple[LayerHelper, Tensor]] = []
        for helper in self.registration.helpers:
            grad = self._gradient_matrix(helper, gradient_decay)
            if grad is not None:
                blocks.append((helper, grad))
        if not blocks:
            return None
        curved = [h for h, _ in blocks if not self._damping_only(h)]
        # a block whose every recording so far was rejected as non-finite has no curvature to step with yet
        missing = [h.name for h in curved if self.factors[h.name][1].value is None]
        if missing:
            self._skip(f"no finite curvature recorded yet for '{missing[0]}': its statistics were non-finite")
            return None
        if not self._refresh_eigenbases(curved):
            self._skip("no eigendecomposition available yet")
            return None

        directions = []
        for helper, grad in blocks:
            block_damping = free if isinstance(helper, FreeParameterHelper) else damping
            if self._damping_only(helper):
                directions.append(grad / block_damping)
                continue
            a, g = self.factors[helper.name]
            a.to_(grad.device)
            g.to_(grad.device)
            directions.append(precondition(grad, a, g, block_damping))
        # Σ⟨V, ∇⟩ over every block of this optimizer, free parameters included: the predicted KL of the step is ½η²Σ⟨V, ∇⟩.
        # It is finite exactly when every gradient and direction is (the factors are finite by construction),
        # so it doubles as the check that keeps a NaN or inf from ever reaching the parameters.
        vg_sum = float(torch.stack([(v * grad).sum() for v, (_, grad) in zip(directions, blocks)]).sum())
        if not math.isfinite(vg_sum):
            self._skip("non-finite gradient or natural gradient")
            return None
        return [h for h, _ in blocks], directions, vg_sum

    def _apply(self, helpers: list[LayerHelper], directions: list[Tensor], nu: float) -> None:
        """Heavy-ball momentum on the directions scaled by ν: buf ← m·buf + (1−d)·ν·V (with m = 0, buf = ν·V),
        θ ← θ − η·buf."""
        group = self.param_groups[0]
        lr, momentum = group["lr"], group["momentum"]
        dampening = group.get("dampening", 0.0)  # a state dict saved before dampening existed has none
        params: list[Tensor] = []
        steps: list[Tensor] = []
        updates: list[Tensor] = []
        buffers: list[Tensor] = []
        for helper, direction in zip(helpers, directions):
            for param, update in zip(helper.params, helper.from_matrix(direction)):
                if param.grad is None:
                    continue
                state = self.state[param]
                if momentum == 0:  # no buffer to dampen, as in torch's SGD
                    state["momentum_buffer"] = update.mul(nu)
                elif "momentum_buffer" not in state:
                    # the buffer starts at 0, so the first step is dampened too (torch's SGD copies it undampened):
                    # with dampening = momentum this is exactly the TF convention lr·(1−m)
                    state["momentum_buffer"] = update.mul(nu * (1.0 - dampening))
                else:
                    updates.append(update)
                    buffers.append(state["momentum_buffer"])
                params.append(param)
                steps.append(state["momentum_buffer"])
        # one fused call per operation rather than one per tensor
        if buffers:
            torch._foreach_mul_(buffers, momentum)
            torch._foreach_add_(buffers, updates, alpha=nu * (1.0 - dampening))
        torch._foreach_add_(params, steps, alpha=-lr)

    def _gradient_matrix(self, helper: LayerHelper, weight_decay: float) -> Tensor | None:
        if all(p.grad is None for p in helper.params):
            return None
        if (
            self.factors[helper.name][1].value is None
            and not self._damping_only(helper)
            and helper.name not in self._rejected_blocks
        ):
            raise RuntimeError(
                f"KFACOptimizer.step(): no curvature recorded for '{helper.name}'. Run the Fisher loss's forward and "
                "backward inside `with optimizer.record_curvature() as curvature:` before step()"
                + (
                    "; a free parameter needs per-sample gradients: `curvature.per_sample(param, batch_size)` in the "
                    "forward pass or `curvature.backward_per_sample(per_sample_losses)`"
                    if isinstance(helper, FreeParameterHelper)
                    else ""
                )
            )
        grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in helper.params]
        matrix = helper.to_matrix(grads)
        if weight_decay:
            matrix = matrix + weight_decay * helper.to_matrix([p.detach() for p in helper.params])
        return matrix

    def _damping_only(self, helper: LayerHelper) -> bool:
        return self.free_curvature == "damping" and isinstance(helper, FreeParameterHelper)

    def _refresh_eigenbases(self, helpers: list[LayerHelper]) -> bool:
        refresh = self.steps % self.inv_update_freq == 0
        if self.eigh_async:
            return self._refresh_in_background(helpers, refresh)
        due = [
            (helper.name, factor)
            for helper in helpers
            for factor in self.factors[helper.name]
            if (refresh or not factor.decomposed) and factor.value is not None
        ]
        # every process holds the same factors, so every one finds the same list, in the registration's order
        done = self.distributed.decompose(due) if self.distributed is not None else [f.decompose() for _, f in due]
        for (name, _), ok in zip(due, done):
            if not ok:
                self.eigh_failures += 1
                logger.warning("KFACOptimizer: eigendecomposition failed for '%s'; keeping the last good one", name)
        return all(factor.decomposed for helper in helpers for factor in self.factors[helper.name])

    def _refresh_in_background(self, helpers: list[LayerHelper], refresh: bool) -> bool:
        """``eigh_async``: install the decompositions handed to the thread at the last refresh (the step hands it
        the current factors once it has succeeded, :meth:`_hand_over`). A factor without any decomposition yet
        (the first step) cannot wait a period: it is decomposed now."""
        failed = [
            helper.name
            for helper in helpers
            for factor in self.factors[helper.name]
            if not factor.decomposed and factor.value is not None and not factor.decompose()
        ]
        if refresh:
            for (name, which), result in (self._background.take() or {}).items():
                if result is None:
                    failed.append(name)
                else:
                    self.factors[name][which].set_decomposition(*result)
        for name in failed:
            self.eigh_failures += 1
            logger.warning("KFACOptimizer: eigendecomposition failed for '%s'; keeping the last good one", name)
        return all(factor.decomposed for helper in helpers for factor in self.factors[helper.name])

    def _hand_over(self, helpers: list[LayerHelper]) -> None:
        """``eigh_async``, after a refresh step that succeeded: the thread decomposes copies of the current factors.
        A skipped step hands over nothing, so the lag stays one refresh period when it is retried."""
        self._background.submit(
            [
                ((helper.name, which), factor, factor.value.clone())
                for helper in helpers
                for which, factor in enumerate(self.factors[helper.name])
                if factor.value is not None
            ]
        )

    def _skip(self, reason: str) -> None:
        self.skipped_steps += 1
        self.last_predicted_kl = math.nan  # no step, no prediction
        self.last_skip_reason = reason
        logger.warning("KFACOptimizer: step skipped (%s); parameters unchanged", reason)
        return None

    # ------------------------------------------------------------------------------------------------ state

    def state_dict(self) -> dict[str, Any]:
        """Optimizer state plus the K-FAC state under ``"kfac"``: tensors and Python primitives only."""
        state = super().state_dict()
        state["kfac"] = {
            "steps": self.steps,
            "skipped_steps": self.skipped_steps,
            "eigh_failures": self.eigh_failures,
            "rejected_statistics": self.rejected_statistics,
            "stat_decay": self.stat_decay,
            "inv_update_freq": self.inv_update_freq,
            "float32_eigh_dim": self.float32_eigh_dim,
            # eigh_async: the decompositions in flight, which the next refresh installs
            "pending_decompositions": pending_state(self._background.peek()),
            "factors": {name: {"A": a.state_dict(), "G": g.state_dict()} for name, (a, g) in self.factors.items()},
        }
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        state_dict = dict(state_dict)
        kfac = state_dict.pop("kfac", None)
        if kfac is None:
            raise ValueError("KFACOptimizer.load_state_dict: the state dict has no 'kfac' entry (not a KFACOptimizer's)")
        if set(kfac["factors"]) != set(self.factors):
            raise ValueError(
                "KFACOptimizer.load_state_dict: the saved blocks do not match this model's "
                f"(saved: {sorted(kfac['factors'])}, model: {sorted(self.factors)})"
            )
        super().load_state_dict(state_dict)
        for helper in self.registration.helpers:
            param = helper.params[0]
            a, g = self.factors[helper.name]
            saved = kfac["factors"][helper.name]
            a.load_state_dict(saved["A"], param.device, param.dtype)
            g.load_state_dict(saved["G"], param.device, param.dtype)
        for key in ("steps", "skipped_steps", "eigh_failures", "rejected_statistics", "stat_decay", "inv_update_freq"):
            setattr(self, key, kfac[key])
        # a state saved before the setting existed was decomposed in float64 throughout
        self.float32_eigh_dim = kfac.get("float32_eigh_dim")
        self._background.close()
        places = {h.name: (h.params[0].device, h.params[0].dtype) for h in self.registration.helpers}
        pending = pending_from_state(kfac.get("pending_decompositions"), places) if self.eigh_async else None
        self._background = BackgroundDecompositions(pending)


def _all_finite(groups: list[list[Tensor]]) -> list[bool]:
    """For each group of tensors, whether all their elements are finite, with one device synchronization.

    A sum is non-finite exactly when some element is NaN or ±inf (or the finite sum overflows, which for
    gradients and factors is as much a numerical failure), so one reduction per tensor replaces isfinite().
    """
    sums = torch.stack([torch.stack([t.sum() for t in group]).sum() for group in groups])
    return torch.isfinite(sums).tolist()


def _finite(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _integer(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _check(name: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"KFACOptimizer: invalid {name}={value!r}; allowed: {allowed}")
