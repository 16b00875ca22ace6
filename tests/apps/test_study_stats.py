"""The study's statistics: Welch's test from scipy, against the
Welch-Satterthwaite formula sarw-edge computed before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sarw_edge.apps.study.study import welch


def _welch_df(x: np.ndarray, y: np.ndarray) -> float:
    """The degrees of freedom as sarw-edge had them by hand (the oracle)."""
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    return float((vx + vy) ** 2 / (vx**2 / (len(x) - 1) + vy**2 / (len(y) - 1))) if vx + vy > 0 else math.nan


@pytest.mark.parametrize("seed", range(8))
def test_welch_df_is_welch_satterthwaite(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(170, 60, size=int(rng.integers(2, 15)))
    y = rng.normal(50, 5, size=int(rng.integers(2, 15)))
    t, df, p = welch(list(x), list(y))
    assert df == pytest.approx(_welch_df(x, y), rel=1e-12)
    # the t statistic by hand too, and p from the t distribution with that df
    tt = (x.mean() - y.mean()) / math.sqrt(x.var(ddof=1) / len(x) + y.var(ddof=1) / len(y))
    assert t == pytest.approx(tt, rel=1e-12)
    from scipy import stats

    assert p == pytest.approx(2 * stats.t.sf(abs(tt), _welch_df(x, y)), rel=1e-9)


def test_welch_edge_cases() -> None:
    assert all(math.isnan(v) for v in welch([1.0], [2.0, 3.0]))
    t, df, p = welch([5.0, 5.0], [5.0, 5.0])  # no variance at all: undefined
    assert math.isnan(t) and math.isnan(p)
    assert math.isnan(df) and math.isnan(_welch_df(np.array([5.0, 5.0]), np.array([5.0, 5.0])))
    t, df, p = welch([5.0, 5.0], [6.0, 6.0])  # no variance, different means
    assert math.isinf(t) and math.isnan(df)
