"""The report's statistics, pure functions of arrays: paired deltas with Student's t, the two-group trajectory
bootstrap of BM1, Spearman's rank correlation with a bootstrap interval, and the sentences that claim an ordering.

Every interval is a 95% interval. Bootstraps are percentile intervals drawn with a fixed seed (`BOOTSTRAP_SEED`,
`BOOTSTRAP_RESAMPLES` resamples), so a report is the same every time it is written.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """An estimate, its 95% interval [low, high] and the number of units it rests on (NaN bounds: none)."""

    estimate: float
    low: float
    high: float
    n: int

    @property
    def resolved(self) -> bool:
        """Whether the interval excludes zero (a NaN interval resolves nothing)."""
        return bool(self.low > 0.0 or self.high < 0.0)

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2.0


def paired_delta(differences: ArrayLike) -> Interval:
    """Mean of per-frame differences (condition minus reference, the same frames) with its Student t interval.

    NaN bounds with fewer than two differences; a zero-width interval when every difference is the same.
    """
    values = np.asarray(differences, dtype=float)
    if values.size == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(values.mean())
    if values.size < 2:
        return Interval(mean, math.nan, math.nan, int(values.size))
    spread = float(values.std(ddof=1)) / math.sqrt(values.size)
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2.0, values.size - 1)) * spread
    return Interval(mean, mean - half, mean + half, int(values.size))


def _percentile_interval(estimate: float, draws: np.ndarray, n: int) -> Interval:
    draws = draws[np.isfinite(draws)]
    if draws.size == 0:
        return Interval(estimate, math.nan, math.nan, n)
    tail = (1.0 - CONFIDENCE) / 2.0 * 100.0
    low, high = np.percentile(draws, [tail, 100.0 - tail])
    return Interval(estimate, float(low), float(high), n)


def _resampled_means(clusters: Sequence[np.ndarray], rng: np.random.Generator, resamples: int) -> np.ndarray:
    """The frame-weighted mean of `resamples` draws of len(clusters) clusters with replacement."""
    sums = np.array([c.sum() for c in clusters])
    sizes = np.array([c.size for c in clusters], dtype=float)
    picks = rng.integers(0, len(clusters), size=(resamples, len(clusters)))
    return np.asarray(sums[picks].sum(axis=1) / sizes[picks].sum(axis=1))


def cluster_bootstrap_difference(
    groups_a: Sequence[ArrayLike],
    groups_b: Sequence[ArrayLike],
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Interval:
    """mean(A) - mean(B), frame-weighted, with a bootstrap interval that resamples clusters (trajectories).

    BM1's seen and unseen frames are different frames, so nothing pairs them: it is an unpaired difference of
    two group means. Frames of one trajectory are correlated (the same stretch of sky, the same coverage), so
    the resampling unit is the trajectory, drawn with replacement within each group; a frame bootstrap would
    treat 12 frames of one trajectory as 12 independent observations. NaN bounds unless each group has at
    least two trajectories. `n` is the number of frames of both groups.
    """
    a = [np.asarray(g, dtype=float) for g in groups_a if np.asarray(g).size]
    b = [np.asarray(g, dtype=float) for g in groups_b if np.asarray(g).size]
    frames = sum(g.size for g in a) + sum(g.size for g in b)
    if not a or not b:
        return Interval(math.nan, math.nan, math.nan, frames)
    estimate = float(np.concatenate(a).mean() - np.concatenate(b).mean())
    if len(a) < 2 or len(b) < 2:
        return Interval(estimate, math.nan, math.nan, frames)
    rng = np.random.default_rng(seed)
    draws = _resampled_means(a, rng, resamples) - _resampled_means(b, rng, resamples)
    return _percentile_interval(estimate, draws, frames)


def spearman_bootstrap(
    x: ArrayLike, y: ArrayLike, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> Interval:
    """Spearman's rho of paired observations with a bootstrap interval over the observations (pairs resampled
    with replacement; draws where one side is constant have no rho and are left out).

    The report passes one observation per trajectory (its Chamfer distance and its mean metric): a trajectory
    has one Chamfer distance, so its frames are not independent observations of the relation, and resampling
    them would count one trajectory's frames as many trajectories. NaN with fewer than three observations.
    """
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xs.shape != ys.shape:
        raise ValueError(f"spearman_bootstrap: x has {xs.size} values, y {ys.size}")
    keep = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = xs[keep], ys[keep]
    n = int(xs.size)
    if n < 3 or np.ptp(xs) == 0.0 or np.ptp(ys) == 0.0:
        return Interval(math.nan, math.nan, math.nan, n)
    estimate = float(stats.spearmanr(xs, ys).statistic)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, n, size=(resamples, n))
    rx, ry = stats.rankdata(xs[picks], axis=1), stats.rankdata(ys[picks], axis=1)
    rx -= rx.mean(axis=1, keepdims=True)
    ry -= ry.mean(axis=1, keepdims=True)
    norms = np.sqrt((rx**2).sum(axis=1) * (ry**2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        draws = (rx * ry).sum(axis=1) / norms  # Pearson on ranks: Spearman's rho of each draw
    return _percentile_interval(estimate, draws, n)


HIGHER_IS_BETTER = {"psnr": True, "ssim": True, "lpips": False}
UNITS = {"psnr": " dB", "ssim": "", "lpips": ""}


def _signed(value: float, digits: int) -> str:
    return f"{value:+.{digits}f}"


def ordering_clause(metric: str, label: str, reference: str, interval: Interval, unit_name: str) -> str:
    """`label` against `reference` in `metric` (the delta is label minus reference): "worse" / "better" only where
    the 95% interval excludes zero, otherwise "not resolved at n = ...". `unit_name` names what n counts."""
    digits = 2 if metric == "psnr" else 3
    unit = UNITS.get(metric, "")
    name = metric.upper()
    numbers = f"{_signed(interval.estimate, digits)}{unit}, 95% CI {_signed(interval.low, digits)} to "
    numbers += _signed(interval.high, digits)
    if not interval.resolved:
        return f"{label} vs {reference} in {name}: not resolved at n = {interval.n} {unit_name} ({numbers})"
    better = (interval.estimate > 0) == HIGHER_IS_BETTER.get(metric, True)
    verdict = "better" if better else "worse"
    return f"{label} {verdict} than {reference} in {name} ({numbers}; n = {interval.n} {unit_name})"


def correlation_clause(metric: str, distance: str, interval: Interval) -> str:
    """Spearman's rho of `distance` with `metric`: a sign claimed only where its interval excludes zero."""
    numbers = f"rho {_signed(interval.estimate, 2)}, 95% CI {_signed(interval.low, 2)} to {_signed(interval.high, 2)}"
    if not interval.resolved:
        return f"{distance} vs {metric.upper()}: not resolved at n = {interval.n} trajectories ({numbers})"
    sign = "rises" if interval.estimate > 0 else "falls"
    return f"{metric.upper()} {sign} with {distance} ({numbers}; n = {interval.n} trajectories)"
