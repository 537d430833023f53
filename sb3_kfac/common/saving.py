"""Saving and loading the K-FAC algorithms: whole-or-nothing zips, settings that older zips lack, and the settings
given to ``load`` written into the loaded optimizers."""

from __future__ import annotations

import io
import json
import os
import pathlib
import shutil
import types
import warnings
import zipfile
from collections.abc import Callable
from typing import Any

import torch
from stable_baselines3.common.utils import ConstantSchedule

from sb3_kfac.common.checks import check
from sb3_kfac.kfac import KFACOptimizer

# what a zip of sb3_kfac 0.2.0 ran with but did not save: its optimizer had no such setting, or its default
LEGACY_KFAC_SETTINGS: dict[str, Any] = dict(dampening=0.0, free_curvature="exact", weight_decay_mode="gradient")
LEGACY_ADAPTIVE_LR_SETTINGS: dict[str, Any] = dict(delta=0.002)

# what KFACAlgorithm adds to SB3's PPO and A2C: left out of a zip for plain SB3 (save_sb3)
OWN_SETTINGS = (
    "vf_fisher_coef",
    "adaptive_lr",
    "adaptive_lr_kwargs",
    "kfac_kwargs",
    "kl_after_update",
    "skipped_updates",
    "critic_skipped_updates",
    "critic_fit",
    "critic_learning_rate",
    "n_critic_epochs",
    "critic_batch_size",
    "critic_kfac_kwargs",
    "distributed",
)

# KFACOptimizer settings that older zips do not have: a loaded optimizer runs with what its state restored (float64
# eigendecompositions; a param group without free_damping) or the constructor's default
NEWER_SETTINGS = ("float32_eigh_dim", "eigh_async", "free_damping")

# load()'s keywords that KFACAlgorithm._apply_loaded_settings writes into the loaded optimizers
LOAD_OVERRIDES = ("learning_rate", "kfac_kwargs", "critic_kfac_kwargs", "adaptive_lr_kwargs", "critic_learning_rate")

# KFACOptimizer settings kept in its param groups, and those kept as its attributes; the others shape its state
GROUP_SETTINGS = ("momentum", "damping", "kl_clip", "weight_decay", "dampening", "free_damping")
ATTRIBUTE_SETTINGS = (
    "stat_decay",
    "inv_update_freq",
    "free_curvature",
    "weight_decay_mode",
    "float32_eigh_dim",
    "eigh_async",
)


def _zip_target(path: Any) -> pathlib.Path | None:
    """The file SB3's ``load`` opens for a path (``.zip`` added as SB3 adds it); None for a file object or a
    missing file (SB3's own error names it)."""
    if not isinstance(path, (str, pathlib.Path)):
        return None
    target = pathlib.Path(path)
    if not target.exists() and pathlib.Path(f"{target}.zip").exists():
        target = pathlib.Path(f"{target}.zip")
    return target if target.exists() else None


def check_zip(algorithm: str, path: Any) -> None:
    """A clear error for a file that is not a whole zip (SB3 reports one as "No data found in the saved file")."""
    target = _zip_target(path)
    if target is None:
        return
    try:
        with zipfile.ZipFile(target) as archive:
            # a cut SB3 zip may still open as one of the torch archives stored inside it: its own "data" is gone
            broken = archive.testzip() or (None if "data" in archive.namelist() else "the entry 'data'")
    except zipfile.BadZipFile:
        broken = "its directory"
    if broken is not None:
        raise ValueError(
            f"{algorithm}.load: {target} is not a whole zip file ({broken} is damaged or missing): truncated or "
            "corrupted, for example by a copy or a save that did not finish"
        )


def saved_settings(path: Any) -> set[str]:
    """The names of the settings in a saved zip's "data" entry (a file object is read and rewound)."""
    if isinstance(path, (str, pathlib.Path)):
        target = _zip_target(path)
        if target is None:
            return set()  # SB3's own error names the missing file
        with zipfile.ZipFile(target) as archive:
            return set(json.loads(archive.read("data")))
    start = path.tell()
    try:
        with zipfile.ZipFile(path) as archive:
            return set(json.loads(archive.read("data")))
    finally:
        path.seek(start)


def atomic_write(path: str | pathlib.Path | io.BufferedIOBase, write: Callable[[Any], None]) -> None:
    """``write`` to a temporary file beside ``path`` (named as SB3 names it: ``.zip`` added without a suffix),
    then rename it into place; a file object is written directly. As SB3's write in place would, a symbolic link is
    written through (the link stays) and an existing file keeps its permissions."""
    if not isinstance(path, (str, pathlib.Path)):
        write(path)
        return
    target = pathlib.Path(path)
    if target.suffix == "":
        target = pathlib.Path(f"{target}.zip")
    target = pathlib.Path(os.path.realpath(target))
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        write(temporary)
        if target.exists():
            shutil.copymode(target, temporary)
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


def same_rate(a: Any, b: Any) -> bool:
    """Whether two learning rates are the same: equal floats (rl-zoo3 wraps them in a ``ConstantSchedule``), or
    schedules of one type and equal attributes (rl-zoo3 builds a new ``LinearSchedule`` for ``lin_0.03`` each run)."""

    def value(rate: Any) -> Any:
        return rate.val if isinstance(rate, ConstantSchedule) else rate

    return _same(value(a), value(b))


def _same(saved: Any, given: Any) -> bool:
    """Whether a given setting is the saved one: a schedule object (SB3's ``LinearSchedule``, δ's) by its type and
    attributes; a function only as itself (one saved and loaded is another object, and says so)."""
    if saved is given or (not callable(saved) and bool(saved == given)):
        return True
    if isinstance(saved, types.FunctionType) or isinstance(given, types.FunctionType):
        return False
    return type(saved) is type(given) and bool(getattr(saved, "__dict__", None)) and vars(saved) == vars(given)


def warn_changed(algorithm: str, name: str, saved: dict[str, Any], changes: dict[str, Any]) -> None:
    """Say which settings given to ``load`` replace what the model trained with: rl-zoo3's ``-i`` passes its whole
    YAML entry, whose values may be a later version's defaults."""
    changed = {key: (saved[key], value) for key, value in changes.items() if key in saved and not _same(saved[key], value)}
    if changed:
        replaced = ", ".join(f"{key} {new!r} (saved: {old!r})" for key, (old, new) in changed.items())
        warnings.warn(
            f"{algorithm}.load: {name} given here replace the saved ones: {replaced}; pass the saved values to keep them",
            stacklevel=4,
        )


def apply_kfac_settings(
    algorithm: str, name: str, optimizer: KFACOptimizer, current: dict[str, Any], changes: dict[str, Any]
) -> dict[str, Any]:
    """Write ``changes`` into a loaded optimizer; returns the settings it now has."""
    merged = {**current, **changes}
    for key, value in changes.items():
        if key not in GROUP_SETTINGS + ATTRIBUTE_SETTINGS and value != current.get(key):
            check(algorithm, f"{name} {key}", value, False, f"the saved {current.get(key)!r}, which shapes the saved state")
    try:  # the optimizer's own checks, on a throwaway one (its distributed setting too, which eigh_async depends on)
        KFACOptimizer(torch.nn.Linear(1, 1), **merged, distributed=optimizer.distributed)
    except ValueError as error:
        raise ValueError(f"{algorithm}: {error}") from error
    for group in optimizer.param_groups:
        group.update({key: merged[key] for key in GROUP_SETTINGS})
    for key in ATTRIBUTE_SETTINGS:
        setattr(optimizer, key, merged[key])
    return merged


def optimizer_setting(optimizer: KFACOptimizer, key: str) -> Any:
    """The value of one of ``kfac_kwargs``' settings that ``optimizer`` runs with (in its param groups or as an
    attribute)."""
    return optimizer.param_groups[0].get(key) if key in GROUP_SETTINGS else getattr(optimizer, key)
