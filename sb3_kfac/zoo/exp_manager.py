"""rl-zoo3's ExperimentManager, told about our algorithms."""

from __future__ import annotations

import difflib
import inspect
import math
import os
import tempfile
from collections.abc import Callable
from typing import Any
from unittest import mock

from rl_zoo3 import hyperparams_opt
from rl_zoo3.callbacks import SaveVecNormalizeCallback
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.utils import LinearSchedule

from sb3_kfac.common.callbacks import KLAdaptiveLR
from sb3_kfac.common.critic import CRITIC_KFAC_DEFAULTS
from sb3_kfac.common.distributed import Distributed
from sb3_kfac.common.kfac_update import KFAC_DEFAULTS
from sb3_kfac.zoo.registration import ALGORITHMS, hyperparams_path

#: keys of a YAML entry that rl-zoo3 consumes itself instead of passing them to the algorithm
ZOO_KEYS = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "normalize",
        "env_wrapper",
        "vec_env_wrapper",
        "frame_stack",
        "callback",
        "monitor_kwargs",
        "env_kwargs",
    }
)
#: constructor arguments that rl-zoo3 sets from its command line (an entry setting them would clash)
SET_BY_ZOO = frozenset({"self", "env", "seed", "verbose", "device", "tensorboard_log", "_init_setup_model"})
#: nested keyword dicts of our algorithms, accepted as a YAML mapping or as a "dict(...)" string like policy_kwargs
NESTED_KEYS: dict[str, frozenset[str]] = {
    "kfac_kwargs": frozenset(KFAC_DEFAULTS),
    "critic_kfac_kwargs": frozenset(CRITIC_KFAC_DEFAULTS),
    "adaptive_lr_kwargs": frozenset(inspect.signature(KLAdaptiveLR.__init__).parameters) - {"self"},
}


class KFACExperimentManager(ExperimentManager):
    """rl-zoo3's :class:`~rl_zoo3.exp_manager.ExperimentManager` with additions for our algorithms.

    - Without ``--conf-file``, the hyperparameters come from our packaged file (``sb3_kfac/zoo/hyperparams``)
      instead of rl-zoo3's, which has no entries for them.
    - The entry, with ``-params`` applied, is checked before any environment or model is built: a key the
      algorithm does not accept is an error that names it, with the closest allowed key.

    With ``--save-freq`` and a normalized environment, every checkpoint also saves the VecNormalize statistics
    (``rl_model_vecnormalize_<steps>_steps.pkl``, and ``<env>/vecnormalize.pkl``, where ``-i`` and ``enjoy`` look),
    so a run killed after a checkpoint resumes and replays with its normalization.

    During ``-optimize`` the sampled ``kfac_kwargs`` and ``adaptive_lr_kwargs`` are merged into the entry's
    instead of replacing them, so that a knob the sampler does not search keeps the entry's value.

    Started by torchrun with more than one process (``WORLD_SIZE`` > 1), the run is data-parallel
    (:mod:`sb3_kfac.common.distributed`): every rank trains with ``distributed=True`` and ``n_timesteps`` / world
    size steps of its own (``-n`` is the run's total), and rank 0 alone writes the run's folder, evaluates,
    checkpoints and saves; the other ranks' monitor files go to a temporary folder.
    """

    def __init__(self, args: Any, algo: str, env_id: str, *positional: Any, config: str | None = None, **kwargs: Any) -> None:
        if config is None and algo in ALGORITHMS:
            config = str(hyperparams_path(algo))
        super().__init__(args, algo, env_id, *positional, config=config, **kwargs)  # type: ignore[misc]
        self.distributed: Distributed | None = None
        if int(os.environ.get("WORLD_SIZE", "1")) > 1:
            if algo not in ALGORITHMS:
                raise ValueError(f"distributed training (torchrun): invalid --algo {algo!r}; allowed: {sorted(ALGORITHMS)}")
            if self.optimize_hyperparameters:
                raise ValueError("distributed training (torchrun): -optimize is not supported; run it in one process")
            self.distributed = Distributed()
        self._scratch: tempfile.TemporaryDirectory | None = None

    @property
    def is_main(self) -> bool:
        """Whether this process writes the run: the only one, or rank 0 of a distributed run."""
        return self.distributed is None or self.distributed.is_main

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> Any:
        processed, *rest = super()._preprocess_hyperparams(hyperparams)
        adaptive = processed.get("adaptive_lr_kwargs")
        if self.algo in ALGORITHMS and isinstance(adaptive, dict) and isinstance(adaptive.get("delta"), str):
            processed["adaptive_lr_kwargs"] = {
                **adaptive,
                "delta": linear_schedule(adaptive["delta"], "adaptive_lr_kwargs delta"),
            }
        if self.distributed is not None:
            processed["distributed"] = self.distributed
            self.n_timesteps = math.ceil(self.n_timesteps / self.distributed.world_size)
        return (processed, *rest)

    def save_trained_model(self, model: BaseAlgorithm) -> None:
        if self.is_main:
            super().save_trained_model(model)

    def create_log_folder(self) -> None:
        """Create the run's folder, taking the next id that is free when it is created.

        rl-zoo3 picks ``<env>_<id>`` at construction as the next id after those listed, and creates the folder
        later, keeping one that exists: two runs started together into one log folder would share it, and one of
        them be lost. A distributed run's ranks other than 0 write into a temporary folder instead.
        """
        if not self.is_main:
            self._scratch = tempfile.TemporaryDirectory(prefix="sb3_kfac_rank_")
            self.save_path = self._scratch.name
            self.params_path = f"{self.save_path}/{self.env_name}"
            self.tensorboard_log = None
            os.makedirs(self.params_path, exist_ok=True)
            return
        prefix = f"{self.env_name}_"
        run_id, _, uuid = os.path.basename(self.save_path)[len(prefix) :].partition("_")
        os.makedirs(self.log_path, exist_ok=True)
        number = int(run_id)
        while True:
            save_path = os.path.join(self.log_path, f"{prefix}{number}{'_' + uuid if uuid else ''}")
            try:
                os.makedirs(save_path)
                break
            except FileExistsError:
                number += 1
        self.save_path = save_path
        self.params_path = f"{save_path}/{self.env_name}"
        super().create_log_folder()

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        hyperparams, saved_hyperparams = super().read_hyperparameters()
        if self.algo in ALGORITHMS:
            for key in NESTED_KEYS:
                if isinstance(hyperparams.get(key), str):
                    # as rl-zoo3 does for policy_kwargs
                    hyperparams[key] = eval(hyperparams[key])
            check_hyperparams(ALGORITHMS[self.algo], hyperparams, f"{self.algo} {self.env_name.gym_id} ({self.config})")
        return hyperparams, saved_hyperparams

    def create_callbacks(self) -> None:
        if not self.is_main:  # rank 0 evaluates, checkpoints and shows progress for all
            return
        super().create_callbacks()
        if self.save_freq > 0 and self.normalize:
            # rl-zoo3's checkpoints carry no VecNormalize statistics (rl-baselines3-zoo#278): a checkpoint resumed
            # (-i) or replayed (enjoy --load-last-checkpoint) after a killed run would start its normalization anew
            for callback in self.callbacks:
                if isinstance(callback, CheckpointCallback):
                    callback.save_vecnormalize = True
            self.callbacks.append(SaveVecNormalizeCallback(save_freq=self.save_freq, save_path=self.params_path))

    def hyperparameters_optimization(self) -> None:
        sample = hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo]
        sample_merged: Callable[..., dict[str, Any]] = lambda *args: merge_nested(self._hyperparams, sample(*args))  # noqa: E731
        # rl-zoo3 calls the sampler without the entry and applies its result with dict.update
        with mock.patch.dict(hyperparams_opt.HYPERPARAMS_SAMPLER, {self.algo: sample_merged}):
            super().hyperparameters_optimization()


def linear_schedule(value: str, name: str) -> LinearSchedule:
    """rl-zoo3's ``lin_<start>`` (as its ``learning_rate: lin_3e-4``): from ``start`` at the beginning of ``learn()``
    to 0 at its end, as SB3's picklable :class:`~stable_baselines3.common.utils.LinearSchedule`.

    :param value: the YAML value
    :param name: the key, for the error
    """
    prefix, _, start = value.partition("_")
    try:
        if prefix != "lin":
            raise ValueError
        return LinearSchedule(float(start), 0.0, 1.0)
    except ValueError:
        raise ValueError(f"invalid {name} {value!r}; allowed: a number, or 'lin_<start>' (linear from start to 0)") from None


def merge_nested(base: dict[str, Any], sampled: dict[str, Any]) -> dict[str, Any]:
    """``sampled``, with its nested keyword dicts completed from ``base``'s.

    :param base: the YAML entry (preprocessed)
    :param sampled: what a sampler returned
    """
    merged = dict(sampled)
    for key in NESTED_KEYS:
        if isinstance(base.get(key), dict) and isinstance(sampled.get(key), dict):
            merged[key] = {**base[key], **sampled[key]}
    return merged


def check_hyperparams(algorithm_class: type[BaseAlgorithm], hyperparams: dict[str, Any], where: str) -> None:
    """Raise a ``ValueError`` naming the first key of an rl-zoo3 entry that ``algorithm_class`` does not accept.

    :param algorithm_class: the algorithm the entry configures
    :param hyperparams: the entry, as rl-zoo3 read it (before its preprocessing)
    :param where: the algorithm, env id and file, for the message
    """
    for key in hyperparams:
        if key in SET_BY_ZOO:
            raise ValueError(f"{where}: {key!r} is set by rl-zoo3's command line, not in the entry")
    accepted = set(inspect.signature(algorithm_class.__init__).parameters) - SET_BY_ZOO
    _check_keys(hyperparams, accepted | ZOO_KEYS, f"{where}: unknown hyperparameter")
    for key, allowed in NESTED_KEYS.items():
        if key not in accepted or hyperparams.get(key) is None:
            continue
        value = hyperparams[key]
        if not isinstance(value, dict):
            raise ValueError(f"{where}: {key} must be a mapping or a 'dict(...)' string, got {value!r}")
        _check_keys(value, set(allowed), f"{where}: unknown {key} key")


def _check_keys(entry: dict[str, Any], allowed: set[str], what: str) -> None:
    for key in entry:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{what} {key!r}{hint}; allowed: {sorted(allowed)}")
