"""The algorithms' checks of their arguments: an error that names the parameter and the allowed values, and the
stack level that points a warning at the user's own line."""

from __future__ import annotations

import difflib
import math
import numbers
import pathlib
import sys
from collections.abc import Iterable, Mapping
from types import FrameType
from typing import Any

import stable_baselines3

_LIBRARIES = (str(pathlib.Path(__file__).resolve().parents[1]), str(pathlib.Path(stable_baselines3.__file__).resolve().parent))


def caller_level() -> int:
    """The ``stacklevel`` of the first caller outside sb3_kfac and SB3 (for a warning raised from deep in SB3's
    constructors, whose depth differs between algorithms)."""
    frame: FrameType | None = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_code.co_filename.startswith(_LIBRARIES):
        frame, level = frame.f_back, level + 1
    return level


def check_learning_rate(algorithm: str, learning_rate: Any, frozen: bool = False) -> float:
    """The initial learning rate, checked: a finite float > 0, or a schedule starting at one.

    :param frozen: also allow 0 (a loaded model that is not to learn: rl-zoo3's enjoy loads with a rate of 0)
    """
    bound = ">= 0" if frozen else "> 0"
    if not (finite(learning_rate) or callable(learning_rate)):
        check(algorithm, "learning_rate", learning_rate, False, f"a finite float {bound} or a schedule")
    if callable(learning_rate):
        initial = learning_rate(1.0)
        ok = finite(initial) and (initial >= 0 if frozen else initial > 0)
        allowed = f"a schedule starting at a finite value {bound}"
        check(algorithm, "learning_rate", f"a schedule starting at {initial}", ok, allowed)
        return float(initial)
    ok = finite(learning_rate) and (learning_rate >= 0 if frozen else learning_rate > 0)
    check(algorithm, "learning_rate", learning_rate, ok, f"a finite float {bound} (or a schedule)")
    return float(learning_rate)


def known_keys(algorithm: str, name: str, kwargs: Any, allowed: Iterable[str], lr: str | None = None) -> dict[str, Any]:
    """``kwargs`` as a dict, checked: a mapping of allowed keys, an unknown key named with the closest allowed one."""
    if kwargs is None:
        return {}
    if not isinstance(kwargs, Mapping):
        hint = (
            " (a 'dict(...)' string is for rl-zoo3's YAML and -params; in Python pass the dict itself)"
            if isinstance(kwargs, str)
            else ""
        )
        raise ValueError(f"{algorithm}: invalid {name}={kwargs!r}; allowed: a dict{hint}")
    allowed = sorted(allowed)
    for key in kwargs:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            note = f" (the learning rate is {lr})" if lr else ""
            raise ValueError(f"{algorithm}: unknown {name} key {key!r}{hint}; allowed: {allowed}{note}")
    return dict(kwargs)


def finite(value: Any) -> bool:
    """A finite real number, NumPy's scalars included (as SB3 takes them), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def integer(value: Any) -> bool:
    """An integer, NumPy's included, not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check(algorithm: str, name: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{algorithm}: invalid {name}={value!r}; allowed: {allowed}")
