"""Intervals: over seeds, what every learned figure reports (mean and 95 %), and over the
test cases of one run (Wilson's)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["UNBOUNDED", "ci_text", "mean_ci95", "wilson"]

UNBOUNDED = (-math.inf, math.inf)
"""No range: an interval that is not cut (a named metric's range: `elevnav.evaluation.metrics`)."""


def mean_ci95(
    values: list[float], bounds: tuple[float, float] = UNBOUNDED
) -> tuple[float, list[float]]:
    """The mean of `values` (one per training seed, say) and its 95 % interval (Student's t;
    a single value has a zero-width one), cut to the metric's `bounds` ((0, 1) for a rate)."""
    x = np.asarray(values, dtype=float)
    mean = float(x.mean())
    if len(x) < 2:
        return mean, [mean, mean]
    half = _t975(len(x) - 1) * float(x.std(ddof=1)) / math.sqrt(len(x))
    lo, hi = mean - half, mean + half
    return mean, [max(bounds[0], lo), min(bounds[1], hi)]


def wilson(p: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson interval of a rate `p` observed over `n` cases."""
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def _t975(df: int) -> float:
    """The 0.975 quantile of Student's t with `df` degrees of freedom."""
    table = (
        12.706,
        4.303,
        3.182,
        2.776,
        2.571,
        2.447,
        2.365,
        2.306,
        2.262,
        2.228,
        2.201,
        2.179,
        2.160,
        2.145,
        2.131,
        2.120,
        2.110,
        2.101,
        2.093,
        2.086,
        2.080,
        2.074,
        2.069,
        2.064,
        2.060,
        2.056,
        2.052,
        2.048,
        2.045,
        2.042,
    )
    return table[df - 1] if df <= len(table) else 1.96 + 2.4 / df


def ci_text(mean: float, ci: list[float] | None, digits: int, n: int) -> str:
    """`mean [lo, hi]` for a figure over n >= 2 seeds, the bare number for one run."""
    text = f"{mean:.{digits}f}"
    return f"{text} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]" if ci and n >= 2 else text
