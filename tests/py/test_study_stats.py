#!/usr/bin/env python3
"""The interval arithmetic of scripts/domain_study.py against simulation.

Synthetic samples with known means are drawn many times; the standard errors the script
computes must match the scatter of the estimates they describe, and its 90 % intervals must
cover the true value about 90 % of the time. In particular the box-and-thickness combination
(`combined_table`) must count the covariance of two effects measured on the same samples
(`shared_covariance`): without it the standard error is too small. Run by
tests/paper_scripts.rs (or directly: python3 tests/py/test_study_stats.py).
"""

import contextlib
import io
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "scripts"))
import domain_study as ds  # noqa: E402

KEY = "n_cracks"  # a per-area metric: value() divides it by the box's area


def draw(rng, mean, sd, n, side):
    """n summaries whose per-area metric has the given mean and spread."""
    return [{KEY: float(v) * side * side} for v in rng.normal(mean, sd, n)]


def combined(a64, b80, t64, a48, t48):
    """The script's combined effect of one draw, as its main() computes it: (value, standard
    error) and the standard error the same call gives without the covariance."""
    with contextlib.redirect_stdout(io.StringIO()):
        box = {KEY: ds.relative_of(a64, b80, KEY, True, 64, 80)}
        pooled = ds.pooled_table("t", [(48, a48, t48), (64, a64, t64)])
        cov = ds.shared_covariance(a64, b80, t64, KEY, True, 64, 80, pooled[KEY][3][64])
        rel, full, _ = ds.combined_table("t", box, pooled, {KEY: cov})[KEY]
        _, plain, _ = ds.combined_table("t", box, pooled, {KEY: 0.0})[KEY]
    return rel, full, plain


def test_relative_interval_covers():
    """`compare`'s 90 % interval of (m_a − m_b)/m_b covers the truth about 90 % of the time,
    with unequal spreads and sizes (Welch)."""
    rng = np.random.default_rng(7)
    truth = 0.50 / 0.45 - 1
    hits, draws = 0, 4000
    for _ in range(draws):
        a = rng.normal(0.50, 0.08, 12)
        b = rng.normal(0.45, 0.03, 20)
        _, lo, hi, _, _ = ds.compare(a, b)
        hits += lo <= truth <= hi
    cover = hits / draws
    assert 0.87 <= cover <= 0.93, cover


def test_combined_counts_the_shared_samples():
    """The box effect (64 against 80) and the 64 × 64 term of the pooled thickness effect
    share their numerator's samples; the combined standard error must match the scatter of
    the combined estimate, and the one without the covariance must fall short of it."""
    rng = np.random.default_rng(11)
    est, full, plain = [], [], []
    for _ in range(3000):
        a64 = draw(rng, 0.50, 0.05, 14, 64)
        b80 = draw(rng, 0.49, 0.05, 14, 80)
        t64 = draw(rng, 0.47, 0.05, 14, 64)
        a48 = draw(rng, 0.50, 0.05, 14, 48)
        t48 = draw(rng, 0.47, 0.05, 14, 48)
        r, f, p = combined(a64, b80, t64, a48, t48)
        est.append(r)
        full.append(f)
        plain.append(p)
    scatter = float(np.std(est, ddof=1))
    with_cov, without = float(np.mean(full)), float(np.mean(plain))
    assert abs(with_cov / scatter - 1) < 0.06, (with_cov, scatter)
    assert without / scatter < 0.95, (without, scatter)


def test_combined_table_prints_the_covariance_interval():
    """`combined_table` widens its interval by the covariance it is given."""
    box = {KEY: (0.01, 0.03, 20.0)}
    thick = {KEY: (0.05, 0.02, 30.0, {64: 0.5})}

    def printed(cov):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            ds.combined_table("test", box, thick, {KEY: cov})
        row = [line for line in out.getvalue().splitlines() if line.startswith("| cracks")][0]
        lo, hi = row.split("|")[5].split("…")
        return float(lo.strip().rstrip("%")), float(hi.strip().rstrip("%"))

    lo0, hi0 = printed(0.0)
    lo1, hi1 = printed(2e-4)
    assert lo1 < lo0 and hi1 > hi0, (lo0, hi0, lo1, hi1)



def test_widened_spread_undoes_the_bootstrap_bias():
    """`abraded_study.widened` scales each column's deviations so that the spread a bootstrap
    draws (ddof = 0) equals the measured sample variance (ddof = 1); means and missing values
    stay."""
    import abraded_study as ab

    rng = np.random.default_rng(3)
    rows = rng.normal(1.0, 0.2, (7, 2))
    rows[2, 1] = np.nan
    w = ab.widened(rows)
    for c in range(2):
        ok = np.isfinite(rows[:, c])
        assert np.isnan(w[~ok, c]).all()
        assert abs(w[ok, c].mean() - rows[ok, c].mean()) < 1e-12
        assert abs(np.var(w[ok, c]) / np.var(rows[ok, c], ddof=1) - 1) < 1e-12
    # dropping the factor (a plain copy) would fail the check above
    assert abs(np.var(rows[:, 0]) / np.var(rows[:, 0], ddof=1) - 1) > 0.1



def test_repeated_runs_enter_the_regression_once():
    """`distinct_runs` leaves out a run that two pipelines share (same thickness, seed and
    results), and keeps a different run of the same loose sample."""
    run = {"n_broken": 2000.0, "n_cracks": 1100.0, "abrasion_time": 2100.0}
    other = dict(run, n_cracks=1090.0)
    samples = [(50, 5.6, run, "a", 1, "domain48t50"), (50, 5.7, dict(run), "b", 1, "domain48t50u1"),
               (50, 5.7, other, "b", 6, "domain48t50u1"), (30, 5.5, dict(run), "a", 1, "domain48")]
    kept, repeats = ds.distinct_runs(samples)
    assert repeats == 1 and [x[5] for x in kept] == ["domain48t50", "domain48t50u1", "domain48"], kept


def test_cluster_robust_errors_match_the_scatter():
    """`least_squares` with runs bonded twice from one loose sample (a shared effect on the
    pair, and a regressor set by the sample): its cluster-robust standard error of the slope
    matches the scatter of the slope over many draws, where the classical one is too small.
    With every cluster a single run it gives the classical error."""
    rng = np.random.default_rng(11)
    g = 40
    slopes, robust, classical = [], [], []
    for _ in range(2000):
        x = np.repeat(rng.normal(0, 1, g), 2) + rng.normal(0, 0.1, 2 * g)
        y = 1.0 + 0.5 * x + np.repeat(rng.normal(0, 1, g), 2) + rng.normal(0, 0.3, 2 * g)
        X = np.c_[np.ones(2 * g), x]
        b, se, groups = ds.least_squares(X, y, np.repeat(np.arange(g), 2))
        assert groups == g
        _, plain, _ = ds.least_squares(X, y, np.arange(2 * g))
        slopes.append(b[1])
        robust.append(se[1])
        classical.append(plain[1])
    scatter = float(np.std(slopes, ddof=1))
    assert abs(np.mean(robust) / scatter - 1) < 0.08, (np.mean(robust), scatter)
    assert np.mean(classical) / scatter < 0.85, (np.mean(classical), scatter)


if __name__ == "__main__":
    for name, fn in list(globals().items()):
        if name.startswith("test_"):
            fn()
            print(f"{name}: ok")
