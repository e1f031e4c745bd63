"""Aggregate statistics across tasks, as the RL field reports them (Agarwal et al., "Deep RL at
the edge of the statistical precipice", NeurIPS 2021; the `rliable` library, whose definitions
these match: `tests/test_aggregate.py` checks them against scipy, which rliable calls).

Scores are arrays (runs, tasks): one row per independent run (a training seed, a pipeline
seed), one column per task (a family, a speed, a (family, speed) cell); here a score is a
success rate in [0, 1].

- `iqm`: the interquartile mean, the mean of the middle 50% of all runs x tasks scores
  (scipy's `trim_mean(proportiontocut=0.25)` on the flattened array: int(0.25 N) cut at each end).
- `stratified_bootstrap`: a percentile interval of any statistic, resampling the runs with
  replacement within each task (rliable's `StratifiedBootstrap`: entry (n, m) of a resample
  is the score of a random run on task m).
- `probability_of_improvement`: P(X > Y), per task the Mann-Whitney U of X's runs against Y's
  over nx ny (a tie counts one half), averaged over tasks; its interval resamples X and Y
  independently, each stratified by task.
- `performance_profile`: the run-score distribution, the share of all runs x tasks scores
  above each threshold tau, with pointwise stratified-bootstrap intervals.

With one run per task a stratified bootstrap has nothing to resample: the interval is the
point itself (it says nothing about run-to-run spread, and reports should say so).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

CONFIDENCE = 0.95
REPS = 2000


def _scores(scores) -> np.ndarray:
    a = np.asarray(scores, dtype=float)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"scores must be a (runs, tasks) array with at least one of each, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("scores must be finite")
    return a


def iqm(scores) -> float:
    """Interquartile mean of all runs x tasks scores (runs, tasks) -> float."""
    flat = np.sort(_scores(scores).ravel())
    cut = int(0.25 * len(flat))
    return float(flat[cut : len(flat) - cut].mean())


def resample(scores: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One stratified resample of (runs, tasks): each entry a random run of its own task."""
    runs, tasks = scores.shape
    return scores[rng.integers(runs, size=(runs, tasks)), np.arange(tasks)]


def _interval(values: np.ndarray, confidence: float) -> tuple[float, float]:
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(values, [tail, 100 - tail], axis=0)
    return low, high


def stratified_bootstrap(scores, statistic: Callable[[np.ndarray], float], rng: np.random.Generator, reps: int = REPS,
                         confidence: float = CONFIDENCE) -> tuple[float, float, float]:  # fmt: skip
    """(point, low, high): `statistic` of `scores` (runs, tasks) and its percentile interval."""
    a = _scores(scores)
    boot = np.array([statistic(resample(a, rng)) for _ in range(reps)])
    low, high = _interval(boot, confidence)
    return float(statistic(a)), float(low), float(high)


def probability_of_improvement(x, y) -> float:
    """P(X > Y): x (runs_x, tasks) and y (runs_y, tasks) on the same tasks -> [0, 1]."""
    x, y = _scores(x), _scores(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must score the same tasks: {x.shape[1]} vs {y.shape[1]}")
    a, b = x[:, None, :], y[None, :, :]  # (runs_x, runs_y, tasks)
    per_task = ((a > b) + 0.5 * (a == b)).mean(axis=(0, 1))
    return float(per_task.mean())


def probability_of_improvement_interval(x, y, rng: np.random.Generator, reps: int = REPS,
                                        confidence: float = CONFIDENCE) -> tuple[float, float, float]:  # fmt: skip
    """(point, low, high) of P(X > Y), X and Y resampled independently, each stratified by task."""
    x, y = _scores(x), _scores(y)
    boot = np.array([probability_of_improvement(resample(x, rng), resample(y, rng)) for _ in range(reps)])
    low, high = _interval(boot, confidence)
    return probability_of_improvement(x, y), float(low), float(high)


def run_score_distribution(scores, taus) -> np.ndarray:
    """(T,) share of all runs x tasks scores strictly above each tau."""
    a = _scores(scores)
    return (a.ravel()[None, :] > np.asarray(taus, dtype=float)[:, None]).mean(axis=1)


def performance_profile(scores, taus, rng: np.random.Generator, reps: int = REPS,
                        confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(profile, low, high), each (T,): the run-score distribution and its pointwise interval."""
    a = _scores(scores)
    boot = np.array([run_score_distribution(resample(a, rng), taus) for _ in range(reps)])
    low, high = _interval(boot, confidence)
    return run_score_distribution(a, taus), low, high
