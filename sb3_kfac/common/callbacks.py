"""The report's KL-adaptive learning rate, as an SB3 callback."""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, ConvertCallback

logger = logging.getLogger(__name__)

#: δ: a number, or a function of SB3's ``progress_remaining`` (1 at the start of ``learn()``, 0 at its end)
Delta = float | Callable[[float], float]


class KLAdaptiveLR(BaseCallback):
    """Adapt the learning rate η after each policy update from the KL it caused (Song & Wu, Sec. 3.2).

    With the measured KL = mean over the batch of KL(π_old ‖ π_new) (SB3's ``kl_divergence``, so every action
    distribution works): KL ≥ 2δ → η ← η / factor; KL ≤ δ / 2 → η ← factor · η; otherwise η is kept. η stays
    in [min_lr, max_lr]. The new η is written into the optimizer, whose state is saved with the model.

    δ may follow a schedule, as SB3's learning rates do: a function of ``progress_remaining``, read at the
    progress of the update whose KL it judges. ``LinearSchedule(0.02, 0.0, 1.0)`` (SB3's, picklable, so saved with
    the model) anneals the trust region to 0 over ``learn()``, as PPO anneals its learning rate; rl-zoo3's YAML
    takes ``delta: lin_0.02`` for it.

    PPOKFAC and ACKTR add this callback to ``learn()`` themselves when ``adaptive_lr=True`` (the default),
    configured by their ``adaptive_lr_kwargs``; passing one in ``callback`` replaces theirs. It needs an
    algorithm that measures the KL of its update (``kl_after_update``) and does not overwrite η from a
    schedule, which SB3's own PPO and A2C do at every ``train()``.

    :param delta: the trust-region target δ > 0 (0.002, the report's; PPOKFAC and ACKTR configure theirs with
        0.01, so a callback passed in their place without ``delta`` runs at 0.002), or a schedule of
        ``progress_remaining`` that is > 0 at the start and ≥ 0 at the end
    :param factor: the adaptation factor (> 1)
    :param min_lr: lower bound of η (> 0)
    :param max_lr: upper bound of η (≥ min_lr)
    :param verbose: 1 prints every change of η
    """

    def __init__(
        self, delta: Delta = 0.002, factor: float = 1.5, min_lr: float = 1e-8, max_lr: float = 1.0, verbose: int = 0
    ) -> None:
        super().__init__(verbose)
        if callable(delta):
            ends = _values(delta, (1.0, 0.0))
            ok = ends is not None and ends[0] > 0 and ends[1] >= 0
            _check("delta", delta, ok, "a schedule of progress_remaining, > 0 at the start (1) and >= 0 at the end (0)")
        else:
            ok = isinstance(delta, numbers.Real) and not isinstance(delta, bool) and math.isfinite(delta) and delta > 0
            _check("delta", delta, ok, "a finite number > 0, or a schedule of progress_remaining")
        _check("factor", factor, factor > 1, "> 1")
        _check("min_lr", min_lr, min_lr > 0, "> 0")
        _check("max_lr", max_lr, max_lr >= min_lr, f">= min_lr ({min_lr})")
        self.delta = delta
        self.factor = factor
        self.min_lr = min_lr
        self.max_lr = max_lr
        self._seen_updates = 0

    def target(self, progress_remaining: float | None = None) -> float:
        """δ for an update made at ``progress_remaining`` (needed where δ is a schedule)."""
        if not callable(self.delta):
            return float(self.delta)
        if progress_remaining is None:
            raise ValueError("KLAdaptiveLR: a scheduled delta needs the update's progress_remaining")
        # SB3's progress ends below 0 where a run is not a whole number of rollouts; schedules are defined on [0, 1]
        value = _values(self.delta, (min(max(progress_remaining, 0.0), 1.0),))
        if value is None or value[0] < 0:
            raise ValueError(
                f"KLAdaptiveLR: invalid delta={self.delta!r} at progress_remaining {progress_remaining}; allowed: >= 0"
            )
        return value[0]

    def adapted(self, lr: float, kl: float, progress_remaining: float | None = None) -> float:
        """The learning rate after an update with learning rate ``lr``, made at ``progress_remaining`` (needed where
        δ is a schedule), that caused a KL of ``kl``."""
        delta = self.target(progress_remaining)
        if kl >= 2 * delta:
            lr = lr / self.factor
        elif kl <= delta / 2:
            lr = lr * self.factor
        return min(max(lr, self.min_lr), self.max_lr)

    def _init_callback(self) -> None:
        if not getattr(self.model, "adaptive_lr", False) or not hasattr(self.model, "kl_after_update"):
            raise ValueError(
                f"KLAdaptiveLR needs an algorithm that measures its update's KL and keeps the adapted learning rate: "
                f"PPOKFAC or ACKTR with adaptive_lr=True (got {type(self.model).__name__}"
                + (" with adaptive_lr=False)" if hasattr(self.model, "adaptive_lr") else ")")
            )
        # updates before this learn() call (a loaded model's) were adapted for already; SB3 counts updates in a
        # private attribute only (its logger's train/n_updates is not readable from here)
        self._seen_updates = self.model._n_updates

    def _on_step(self) -> bool:
        return True

    # SB3 has no callback event after train(): the next rollout's start, and the end of training, follow it
    def _on_rollout_start(self) -> None:
        self._adapt()

    def _on_training_end(self) -> None:
        self._adapt()

    def _adapt(self) -> None:
        if self.model._n_updates == self._seen_updates:
            return
        self._seen_updates = self.model._n_updates
        kl = self.model.kl_after_update  # type: ignore[attr-defined]
        if kl is None:  # no step was taken (all were skipped): nothing to learn about η
            return
        if not math.isfinite(kl):
            logger.warning("KLAdaptiveLR: non-finite KL %s after the update; learning rate kept", kl)
            return
        optimizer = self.model.policy.optimizer
        lr = optimizer.param_groups[0]["lr"]
        if lr == 0:  # a model loaded not to learn (rl-zoo3's enjoy gives 0): the bounds would set it learning again
            return
        # SB3 keeps the progress its schedules read in a private attribute; it has no public accessor
        progress = self.model._current_progress_remaining
        new_lr = self.adapted(lr, kl, progress)
        for group in optimizer.param_groups:
            group["lr"] = new_lr
        if self.verbose >= 1 and new_lr != lr:
            delta = self.target(progress)
            print(f"KLAdaptiveLR: KL {kl:.5f} (delta {delta:.5g}): learning rate {lr:.5g} -> {new_lr:.5g}")


def callbacks_first(ours: Sequence[BaseCallback], callback: Any) -> Any:
    """``callback`` (as ``learn()`` takes it) with ``ours`` run before it; plain functions become
    ``ConvertCallback``, as SB3 itself runs its old-style callbacks."""
    if not ours:
        return callback
    others = [] if callback is None else callback if isinstance(callback, list) else [callback]
    return [*ours, *(c if isinstance(c, BaseCallback) else ConvertCallback(c) for c in others)]


def _values(schedule: Callable[[float], float], at: tuple[float, ...]) -> tuple[float, ...] | None:
    """A schedule's values at ``at``, or None where one is not a finite number."""
    try:
        values = tuple(float(schedule(progress)) for progress in at)
    except (TypeError, ValueError):
        return None
    return values if all(math.isfinite(v) for v in values) else None


def _check(name: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"KLAdaptiveLR: invalid {name}={value!r}; allowed: {allowed}")


class VecNormalizeGuard(BaseCallback):
    """Keep ``VecNormalize``'s running statistics finite: reject a NaN or inf that would poison them for good.

    One NaN or inf reward (or observation) enters VecNormalize's running return variance (or observation
    statistics) and stays there: every later normalized reward is NaN and every later update would be skipped.
    After each step this callback checks the statistics; non-finite ones are put back as they were at the start
    of the rollout, with a warning, and the running returns that carried the NaN restart at 0. After a reward, the
    rollout that held the poison gives no step (its gradients are not finite); training goes on with the next one.
    An observation that is not finite is an error that names the environment that returned it, raised once the
    statistics are put back (so that a VecNormalize saved afterwards is finite): the policy cannot act on it.
    PPOKFAC and ACKTR add it to ``learn()`` themselves when their environment is normalized.
    """

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.rejected = 0  # how many times the statistics were put back
        self._saved: dict[int, tuple[Any, np.ndarray, np.ndarray, float]] = {}  # id(rms): its values at the rollout's start
        self._watched: list[Any] = []  # the running statistics of the model's VecNormalize that a step can change

    def _statistics(self) -> tuple[list[tuple[str, Any]], list[Any]]:
        """The running statistics that normalize what the model sees, by name (``obs_rms`` where VecNormalize
        normalizes observations, ``ret_rms`` where it scales rewards), and those a step can change (``ret_rms`` is
        updated in training even where it scales nothing, and is saved with the rest)."""
        env = self.model.get_vec_normalize_env()
        if env is None:
            return [], []
        used = []
        if env.norm_obs:
            if isinstance(env.obs_rms, dict):
                used += [(f"obs_rms[{key!r}]", rms) for key, rms in env.obs_rms.items()]
            else:
                used.append(("obs_rms", env.obs_rms))
        if env.norm_reward:
            used.append(("ret_rms", env.ret_rms))
        changing = [rms for name, rms in used if env.training and name != "ret_rms"]
        if env.training:
            changing.append(env.ret_rms)
        return used, changing

    def _on_training_start(self) -> None:
        # values saved in an earlier learn() belong to what was normalized then, perhaps another environment
        self._saved = {}
        used, changing = self._statistics()
        bad = [name for name, rms in used if not _finite_rms(rms)]
        if bad:
            raise ValueError(
                f"VecNormalizeGuard: invalid VecNormalize statistics {', '.join(bad)}: not finite before training "
                "(loaded from a file saved after a NaN or inf reached them?), so there is nothing to put them back to; "
                "allowed: finite statistics (saved before the poison, or fresh ones)"
            )
        self._watch(changing)

    def _on_rollout_start(self) -> None:
        # looked up once per rollout, not on every step of the rollout loop; _on_step keeps them finite in between
        self._watch(self._statistics()[1])

    def _watch(self, changing: list[Any]) -> None:
        """Watch ``changing`` through the rollout, and save what each finite one holds now to put it back to."""
        self._watched = changing
        for rms in self._watched:
            if _finite_rms(rms):
                self._saved[id(rms)] = (rms, rms.mean.copy(), rms.var.copy(), rms.count)

    def _on_step(self) -> bool:
        # a statistic never finite (an unused ret_rms loaded so) has nothing to go back to, and scales nothing
        poisoned = [self._saved[id(rms)] for rms in self._watched if not _finite_rms(rms) and id(rms) in self._saved]
        if poisoned:
            for rms, mean, var, count in poisoned:
                rms.mean, rms.var, rms.count = mean.copy(), var.copy(), count
            env = self.model.get_vec_normalize_env()
            env.returns[~np.isfinite(env.returns)] = 0.0  # type: ignore[union-attr]
            self.rejected += 1
            logger.warning(
                "VecNormalizeGuard: non-finite VecNormalize statistics (a NaN or inf reward or observation) rejected; "
                "kept as they were at the start of the rollout"
            )
            _check_observations(env.get_original_obs(), self.num_timesteps)  # type: ignore[union-attr]
        return True


def _check_observations(observations: Any, timesteps: int) -> None:
    """An error naming the environments whose raw observation is not finite (None: nothing to check)."""
    arrays = observations.values() if isinstance(observations, dict) else [observations]
    bad = sorted(
        {
            int(i)
            for array in arrays
            if array is not None
            for i in np.flatnonzero(~np.isfinite(array).reshape(len(array), -1).all(1))
        }
    )
    if bad:
        raise ValueError(
            f"VecNormalizeGuard: invalid observation from environment {', '.join(map(str, bad))} at step {timesteps}: "
            "not finite; the VecNormalize statistics are put back, but the policy cannot act on it. Allowed: finite "
            "observations (SB3's VecCheckNan finds where they come from)"
        )


def _finite_rms(rms: Any) -> bool:
    return bool(np.isfinite(rms.mean).all() and np.isfinite(rms.var).all() and np.isfinite(rms.count))
