"""The one verdict rule of the reproduction report, and the 95% t-interval it reads.

Every row of ``REPORT.md`` compares a thesis value (with its s.d. where the thesis prints one)
to hrcjax's mean and 95% interval over runs:

1. *reproduced*: the thesis value lies inside hrcjax's 95% interval;
2. else *within the thesis's s.d.*: ``|hrcjax mean - thesis| <= thesis s.d.`` (only where the
   thesis prints an s.d.);
3. else *not reproduced*.

A number without an interval (one run, a count, a budget) is its own interval: it reproduces
the thesis value if it equals it at the thesis's printed precision. A row whose result file is
missing is *not run*.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

__all__ = ["NOT_RUN", "NOT_REPRODUCED", "REPRODUCED", "VERDICTS", "WITHIN_SD", "t_interval",
           "verdict", "welch_interval"]

REPRODUCED = "reproduced"
WITHIN_SD = "within the thesis's s.d."
NOT_REPRODUCED = "not reproduced"
NOT_RUN = "not run"
VERDICTS = (REPRODUCED, WITHIN_SD, NOT_REPRODUCED, NOT_RUN)
"""Every verdict a row can have."""


def verdict(thesis: float, mean: float | None, low: float = math.nan, high: float = math.nan,
            sd: float | None = None, digits: int = 2) -> str:
    """The report's verdict for one row.

    Args:
        thesis: the thesis's printed value. sd: its s.d. where printed (None: not printed).
        mean: hrcjax's mean (None: not run; NaN: no value, e.g. a level never reached).
        low, high: hrcjax's 95% interval (NaN: none, then the mean rounded to ``digits``
            decimals, the thesis's printed precision, is the interval).

    Returns:
        One of :data:`VERDICTS`.
    """
    if mean is None:
        return NOT_RUN
    if math.isnan(mean):
        return NOT_REPRODUCED
    if math.isnan(low) or math.isnan(high):
        low = high = round(mean, digits)
        inside = abs(low - thesis) <= 0.5 * 10.0 ** -(digits + 3)
    else:
        inside = low <= thesis <= high
    if inside:
        return REPRODUCED
    if sd is not None and abs(mean - thesis) <= sd:
        return WITHIN_SD
    return NOT_REPRODUCED


def t_interval(values: Sequence[float] | np.ndarray) -> tuple[float, float, float, int]:
    """Mean, 95% t-interval of the mean and n of ``values`` (interval NaN for n < 2)."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    n = int(v.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(v.mean())
    if n < 2:
        return mean, math.nan, math.nan, n
    half = float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n


def welch_interval(a: Sequence[float] | np.ndarray,
                   b: Sequence[float] | np.ndarray) -> tuple[float, float, float, int]:
    """``mean(a) - mean(b)`` with its 95% Welch t-interval (independent runs) and ``min(n)``;
    the interval is NaN where either sample has fewer than 2 values."""
    x = np.asarray(a, dtype=np.float64).reshape(-1)
    y = np.asarray(b, dtype=np.float64).reshape(-1)
    if x.size == 0 or y.size == 0:
        return math.nan, math.nan, math.nan, 0
    d = float(x.mean() - y.mean())
    n = int(min(x.size, y.size))
    if x.size < 2 or y.size < 2:
        return d, math.nan, math.nan, n
    vx, vy = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = math.sqrt(vx + vy)
    if se == 0.0:
        return d, d, d, n
    df = (vx + vy) ** 2 / (vx**2 / (x.size - 1) + vy**2 / (y.size - 1))
    half = float(stats.t.ppf(0.975, df) * se)
    return d, d - half, d + half, n
