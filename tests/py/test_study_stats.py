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
        b, se, groups, is_robust = ds.least_squares(X, y, np.repeat(np.arange(g), 2))
        assert groups == g and is_robust
        _, plain, _, is_robust = ds.least_squares(X, y, np.arange(2 * g))
        assert not is_robust
        slopes.append(b[1])
        robust.append(se[1])
        classical.append(plain[1])
    scatter = float(np.std(slopes, ddof=1))
    assert abs(np.mean(robust) / scatter - 1) < 0.08, (np.mean(robust), scatter)
    assert np.mean(classical) / scatter < 0.85, (np.mean(classical), scatter)


def test_cluster_robust_errors_are_the_cr1_sandwich():
    """On a small fixed design with clusters of 1, 2 and 3 runs, `least_squares` gives the
    CR1 sandwich written out by hand, factor G/(G − 1) · (n − 1)/(n − k) included (without
    it the errors are 12 % smaller here); with every run its own cluster, or no more clusters
    than coefficients, the classical s²(X'X)⁻¹."""
    x = np.array([0.3, -1.2, 0.8, 2.0, -0.5, 1.1, -0.9, 0.4, 1.6])
    y = np.array([1.4, 0.2, 1.9, 2.8, 0.7, 1.5, 0.1, 1.6, 2.2])
    clusters = ["a", "b", "b", "c", "c", "c", "d", "e", "e"]
    X = np.c_[np.ones(len(x)), x]
    b, se, groups, is_robust = ds.least_squares(X, y, clusters)
    n, k, G = 9, 2, 5
    inv = np.linalg.inv(X.T @ X)
    r = y - X @ inv @ X.T @ y
    meat = sum(np.outer(X[idx].T @ r[idx], X[idx].T @ r[idx])
               for idx in ([0], [1, 2], [3, 4, 5], [6], [7, 8]))
    want = np.sqrt(np.diag(G / (G - 1) * (n - 1) / (n - k) * inv @ meat @ inv))
    assert groups == G and is_robust
    assert np.allclose(se, want, rtol=1e-12, atol=0), (se, want)
    assert np.sqrt(G / (G - 1) * (n - 1) / (n - k)) > 1.12
    classical = np.sqrt(np.diag(r @ r / (n - k) * inv))
    for singles in (list(range(n)), ["a"] * 5 + ["b"] * 4):
        _, se, _, is_robust = ds.least_squares(X, y, singles)
        assert not is_robust and np.allclose(se, classical, rtol=1e-12, atol=0), (se, classical)


def test_a_shared_run_with_missing_values_is_one_run():
    """`same_run` takes two missing values (None or NaN) of a key as equal: a run two
    pipelines share whose summary lacks a value still enters once."""
    run = {"n_broken": 2000.0, "n_cracks": float("nan"), "abrasion_time": 2100.0}
    a = (50, 5.6, run, "a", 1, "domain48t50")
    b = (50, 5.6, dict(run), "b", 1, "domain48t50u1")
    assert ds.same_run(a, b)
    assert not ds.same_run(a, (50, 5.6, dict(run, n_cracks=1.0), "b", 1, "domain48t50u1"))


def test_predictions_leave_out_what_the_fit_saw():
    """`predicted` tests a fit only on samples bonded from loose samples (thickness, seed)
    the fit did not see, and says how many it left out; with fewer than two left it says
    there is none to test instead of printing an empty table."""
    fits = {key: np.array([1.0, 0.0, 0.0]) for key, _, _ in ds.REGRESSED}
    summary = lambda v: {key: v * (48.0 * 48.0 if per_area else 1.0) for key, _, per_area in ds.REGRESSED}
    seen = [(30, 5.6, summary(1.0), "old", seed, "domain48") for seed in (1, 2)]
    # seeds 1 and 2 rebonded (far off the fit) and seeds 3, 4 new (on it)
    group = [(30, 5.6, summary(9.0 if seed < 3 else 1.0), "new", seed, "domain48t30u1") for seed in (1, 2, 3, 4)]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        ds.predicted(fits, group, seen, "title")
        ds.predicted(fits, group[:3], seen, "title")
    text = out.getvalue()
    assert "measured mean (n = 2; 2 bonded from loose samples the fit saw left out)" in text, text
    assert "| 1 | 1 ± 0 | +0.0% |" in text, text
    assert "(none to test: 2 of its 3 samples were bonded from loose samples the fit saw, 1 left)" in text, text


def test_widening_lowers_the_power_of_a_marginal_study():
    """`power_table --widen` draws from the widened spreads of both sides: for a metric whose
    difference sits near the 10 % bound, wider spreads lower its chance to pass, and each
    figure is the same whichever other n the table lists (a generator per thickness and n)."""
    import abraded_study as ab

    rng = np.random.default_rng(5)
    keys = {key: per_area for key, _, per_area in ds.METRICS if key in ab.FIGURE_METRICS}

    def got(mean, n):
        return {seed: {key: float(v) * (48.0 * 48.0 if per_area else 1.0) for key, per_area in keys.items()}
                for seed, v in enumerate(rng.normal(mean, 0.06 * mean, n), 1)}

    data = [("domain48t30u1", 48, None, 30.0, got(1.04, 5)), ("domain48t70u1", 48, None, 70.0, got(1.0, 5))]

    def table(ns, widen):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            ab.power_table(168, data, [70.0], ns, draws=400, widen=widen)
        return {line.split("|")[1].strip(): line for line in out.getvalue().splitlines() if line.startswith("| ") and line[2].isdigit()}

    def cell(row):
        return int(row.split("|")[2].strip().rstrip("%"))

    plain, wide = table([6, 30], False), table([6, 30], True)
    assert table([6], False)["6"] == plain["6"]
    assert cell(wide["6"]) < cell(plain["6"]), (plain, wide)


if __name__ == "__main__":
    for name, fn in list(globals().items()):
        if name.startswith("test_"):
            fn()
            print(f"{name}: ok")
