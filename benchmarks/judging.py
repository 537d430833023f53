"""The statistics that judge one setting against another on per-seed measures: Welch's test and interval,
Holm's correction over a family of comparisons, a non-inferiority bound at a relative margin, and the verdict
words they give."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

ALPHA = 0.05


def mean_ci(values: np.ndarray) -> tuple[float, float]:
    """The 95% t interval of the mean of ``values`` (the mean itself where they have no spread)."""
    if len(values) < 2 or values.std() == 0:
        return float(values.mean()), float(values.mean())
    low, high = stats.ttest_1samp(values, 0.0).confidence_interval(0.95)
    return float(low), float(high)


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float, float]:
    """Mean of a − mean of b, Welch's 95% t interval of it, and Welch's two-sided p-value."""
    difference = float(a.mean() - b.mean())
    if a.std() == 0 and b.std() == 0:  # Welch's test is undefined without spread
        return difference, difference, difference, math.nan
    test = stats.ttest_ind(a, b, equal_var=False)
    low, high = test.confidence_interval(0.95)
    return difference, float(low), float(high), float(test.pvalue)


def holm(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error rate), in the order given; an undefined p counts as 1."""
    pvalues = [1.0 if math.isnan(p) else p for p in pvalues]
    order = np.argsort(pvalues)
    m = len(pvalues)
    adjusted = [1.0] * m
    running = 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[index]))
        adjusted[index] = running
    return adjusted


def not_inferior(a: np.ndarray, b: np.ndarray, margin: float, alpha: float) -> tuple[float, bool]:
    """Welch's one-sided (1 − alpha) lower bound on mean a − λ · mean b, and whether it lies above 0.

    λ = 1 − margin where b's mean is positive, 1 + margin where it is negative: "a is at least (1 − margin) of b's
    level". The margin is relative, so b's sampling error is in the test (a margin computed from b's mean and
    then held fixed would leave it out).
    """
    scale = 1 - margin if b.mean() >= 0 else 1 + margin
    scaled = scale * b
    if a.std() == 0 and b.std() == 0:
        low = float(a.mean() - scaled.mean())
    else:
        low = float(stats.ttest_ind(a, scaled, equal_var=False, alternative="greater").confidence_interval(1 - alpha)[0])
    return low, low > 0


def verdict(difference: float, adjusted_p: float, non_inferior: bool) -> str:
    """Ahead or behind where Holm's correction separates the two; else not inferior at the margin, or undecided."""
    if adjusted_p < ALPHA:
        return "ahead" if difference > 0 else "behind"
    return "not inferior" if non_inferior else "undecided"


def gap_closed(variant: float, defaults: float, pposgd: float) -> float:
    """0 at the defaults' value, 1 at PPOSGD's (NaN when the two do not differ)."""
    gap = pposgd - defaults
    return (variant - defaults) / gap if gap else math.nan


def relative_change(variant: float, baseline: float, pposgd: float) -> float:
    """The change from the baseline in units of PPOSGD's level: (variant − baseline) / |PPOSGD's|."""
    return (variant - baseline) / abs(pposgd) if pposgd else math.nan
