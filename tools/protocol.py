# tools/protocol.py — the aggregate evaluation protocol of Agarwal et al. (2021, "Deep RL at the
# edge of the statistical precipice", the rliable library) and of marl-eval, with numpy only.
# SPDX-License-Identifier: MIT
"""Aggregate metrics over runs x tasks, as rliable defines them, and their stratified bootstrap.

A score table is a list with one 1-D array per task holding that task's runs (tasks may have
different numbers of runs; rliable's (runs x tasks) matrix is the special case of equal counts,
on which every function here gives rliable's value).

  iqm(table)                 interquartile mean: the 25 % trimmed mean of all runs x tasks pooled
                             (floor(n / 4) scores cut from each end of the n sorted scores, as
                             scipy.stats.trim_mean(scores, 0.25, axis=None), which rliable calls)
  optimality_gap(table, g)   g - mean(min(score, g)) over all runs x tasks (g = 1 for win rates)
  score_profile(table, taus) the run-score distribution: for each tau, the fraction of all
                             runs x tasks with score > tau (rliable's performance profile)
  probability_of_improvement(x, y)
                             P(X > Y): per task the Mann-Whitney U statistic of x's runs against
                             y's over (m n), ties counting 1/2, averaged over the tasks
  stratified_bootstrap(f, tables, ...)
                             percentile interval of f(*tables) resampling each task's runs with
                             replacement within the task (and each table independently, rliable's
                             StratifiedIndependentBootstrap when there are two)
"""
import numpy as np


def _pooled(table):
    return np.concatenate([np.asarray(t, dtype=float).ravel() for t in table])


def trim_mean(values, cut=0.25, axis=-1):
    """Mean of `values` along `axis` after cutting floor(cut * n) of the sorted values from each end."""
    v = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = v.shape[axis]
    lo = int(cut * n)
    if 2 * lo >= n:
        raise ValueError("trim_mean: cutting %d of %d values from each end leaves none" % (lo, n))
    return np.take(v, range(lo, n - lo), axis=axis).mean(axis=axis)


def iqm(table):
    return float(trim_mean(_pooled(table)))


def optimality_gap(table, gamma=1.0):
    return float(gamma - np.minimum(_pooled(table), gamma).mean())


def score_profile(table, taus):
    s = _pooled(table)
    return np.array([(s > t).mean() for t in taus])


def _u_fraction(x, y):
    """P(X > Y) + P(X = Y) / 2 from the samples, along the last axis of x and y (broadcast over
    the leading ones): the Mann-Whitney U statistic of x over (m n)."""
    x = np.asarray(x, dtype=float)[..., :, None]
    y = np.asarray(y, dtype=float)[..., None, :]
    return ((x > y) + 0.5 * (x == y)).mean(axis=(-2, -1))


def probability_of_improvement(x_table, y_table):
    if len(x_table) != len(y_table):
        raise ValueError("probability_of_improvement: %d tasks against %d" % (len(x_table), len(y_table)))
    return float(np.mean([_u_fraction(x, y) for x, y in zip(x_table, y_table)]))


# The vectorised versions of the statistics above on bootstrap replicates: each task's runs as a
# (reps x runs) array.
def _iqm_reps(task_reps):
    return trim_mean(np.concatenate(task_reps, axis=1), axis=1)


def _gap_reps(task_reps, gamma=1.0):
    return gamma - np.minimum(np.concatenate(task_reps, axis=1), gamma).mean(axis=1)


def _poi_reps(x_reps, y_reps):
    return np.mean([_u_fraction(x, y) for x, y in zip(x_reps, y_reps)], axis=0)


def _profile_reps(task_reps, taus):
    s = np.concatenate(task_reps, axis=1)
    return np.stack([(s > t).mean(axis=1) for t in taus], axis=1)


REPS = {iqm: _iqm_reps, optimality_gap: _gap_reps, probability_of_improvement: _poi_reps}


def stratified_bootstrap(stat, tables, reps=50000, level=0.95, seed=0, **kw):
    """(point, lo, hi): stat(*tables, **kw) and its percentile interval over `reps` stratified
    bootstrap replicates (numpy's PCG64 seeded with `seed`, so the interval is reproducible).
    stat is iqm, optimality_gap, probability_of_improvement or score_profile (whose point and
    bounds are then arrays over kw["taus"])."""
    rng = np.random.default_rng(seed)
    resampled = []
    for table in tables:
        task_reps = []
        for t in table:
            t = np.asarray(t, dtype=float).ravel()
            task_reps.append(t[rng.integers(0, len(t), size=(reps, len(t)))])
        resampled.append(task_reps)
    if stat is score_profile:
        dist = _profile_reps(*resampled, **kw)
    else:
        dist = REPS[stat](*resampled, **kw)
    point = stat(*tables, **kw)
    lo, hi = np.percentile(dist, [50 * (1 - level), 50 * (1 + level)], axis=0)
    return point, lo, hi
