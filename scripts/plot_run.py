#!/usr/bin/env python3
"""Plot one ssdem run: damage growth, damage per detachment and depth profiles.

Usage::

    python3 scripts/plot_run.py WORKDIR [--abrade FILE] [--analyze FILE]
                                        [--summary FILE] [--out DIR]

WORKDIR holds the outputs of one pipeline run: ``abrade.h5`` (stage abrade),
``analyze.h5`` (stage analyze) and ``summary.json`` (``ssdem analyze --json``).
``--abrade``, ``--analyze`` and ``--summary`` override those names (a relative
name is taken inside WORKDIR); ``--out`` is the folder for the figures
(default WORKDIR, created if missing). Three PNG files are written, after the
figures of Iordanoff et al. (2008):

``damage_vs_time.png`` (Fig. 7)
    Detached particles N_d and broken joints N_bj against abrasion time, from
    the ``/ssdem/series`` of abrade.h5. The series also holds the rows of the
    earlier stages (sintering, compaction); only the rows from the start of
    abrasion on are drawn (rows with time >= the ``/ssdem/state`` attribute
    ``abrade_start_time``), with time counted from that start. When the
    attribute ``abrade_start_step`` is < 0 (no abrasion), or no start time is
    recorded, every row is drawn against the simulation time.
``broken_vs_detached.png`` (Fig. 8)
    N_bj against N_d over the same rows, with the "ideal" line
    N_bj = j N_d, j = ``joints_per_particle`` of summary.json (default 5).
``profiles.png`` (Figs. 9 and 10)
    Left: particle, broken-joint and crack densities against height h from
    ``/ssdem/analysis`` of analyze.h5, with the roughness and SSD extents, the
    mean surface h_s, the height under which 90 % of the cracks lie, and the bulk
    density marked. Right: broken-joint density on a log axis with the
    exponential fit rho(h) = A exp(-h / decay_length); A is the least-squares
    value of ln rho over the positive bins (the bins the fit in
    src/analysis/profiles.rs uses), R² is ``decay_fit_r2``.

The paths of the PNG files are printed, one a line, then a short summary of
the run. A missing or unreadable input gives a one-line error and exit
status 1. Only matplotlib (Agg backend), numpy, h5py and the standard library
are used; the input files are opened read-only.
"""

import argparse
import json
import math
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402

SERIES_GROUP = "/ssdem/series"
STATE_GROUP = "/ssdem/state"
ANALYSIS_GROUP = "/ssdem/analysis"
DEFAULT_JOINTS_PER_PARTICLE = 5.0
DPI = 130


class InputError(Exception):
    """An input file is missing or does not hold what is expected."""


# --------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------


def require_file(path):
    """Raise InputError unless ``path`` is an existing regular file."""
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")


def open_h5(path):
    """Open HDF5 file ``path`` read-only; InputError if it is not readable."""
    require_file(path)
    try:
        return h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"{path}: cannot open as HDF5 ({e})") from None


def get_group(f, name, path):
    """Return HDF5 group ``name`` of open file ``f``; InputError if absent."""
    group = f.get(name)
    if not isinstance(group, h5py.Group):
        raise InputError(f"{path}: missing group {name}")
    return group


def read_dataset(group, name, path):
    """Return 1-D dataset ``name`` of ``group`` as a numpy array."""
    if not isinstance(group.get(name), h5py.Dataset):
        raise InputError(f"{path}: missing dataset {group.name}/{name}")
    data = np.asarray(group[name][()])
    if data.ndim != 1:
        raise InputError(f"{path}: {group.name}/{name} is not 1-D")
    return data


def read_series(path):
    """Read the abrasion rows of ``/ssdem/series`` from abrade.h5.

    Returns a dict with the series arrays restricted to the abrasion rows,
    plus ``t`` (time since the start of abrasion, or the simulation time when
    there was no abrasion) and ``abraded`` (False when there was none).
    """
    names = ("step", "time", "detached", "broken",
             "upper_z", "force_x", "force_z", "kinetic")
    with open_h5(path) as f:
        group = get_group(f, SERIES_GROUP, path)
        state = get_group(f, STATE_GROUP, path)
        series = {n: read_dataset(group, n, path) for n in names if n in group}
        for n in ("step", "time", "detached", "broken"):
            if n not in series:
                raise InputError(f"{path}: missing dataset {SERIES_GROUP}/{n}")
        start_step = state.attrs.get("abrade_start_step")
        start_time = state.attrs.get("abrade_start_time")

    lengths = {len(v) for v in series.values()}
    if len(lengths) != 1:
        raise InputError(f"{path}: {SERIES_GROUP} datasets differ in length")

    abraded = start_time is not None and not (
        start_step is not None and int(start_step) < 0)
    if abraded:
        start_time = float(start_time)
        # The first abrasion row carries abrade_start_time itself; a relative
        # slack far below one time step absorbs any rounding of the time.
        slack = 1e-9 * max(1.0, abs(start_time))
        keep = series["time"] >= start_time - slack
        series = {n: v[keep] for n, v in series.items()}
        series["t"] = np.maximum(series["time"] - start_time, 0.0)
    else:
        series["t"] = series["time"].astype(float)
    series["abraded"] = abraded
    return series


def read_profiles(path):
    """Read the depth profiles of ``/ssdem/analysis`` from analyze.h5.

    ``crack_density`` is optional (older files lack it); it is None then.
    """
    with open_h5(path) as f:
        group = get_group(f, ANALYSIS_GROUP, path)
        prof = {n: read_dataset(group, n, path).astype(float)
                for n in ("h", "particle_density", "broken_density")}
        prof["crack_density"] = (read_dataset(group, "crack_density", path)
                                 .astype(float)
                                 if "crack_density" in group else None)
    n = len(prof["h"])
    if any(v is not None and len(v) != n for v in prof.values()):
        raise InputError(f"{path}: {ANALYSIS_GROUP} datasets differ in length")
    return prof


def read_summary(path):
    """Read summary.json (a JSON object) into a dict."""
    require_file(path)
    try:
        with open(path, encoding="utf-8") as f:
            summary = json.load(f)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON ({e.msg}, line {e.lineno})")
    if not isinstance(summary, dict):
        raise InputError(f"{path}: not a JSON object")
    return summary


def number(summary, key, default=None):
    """Return summary[key] as a finite float, or ``default`` (null, missing)."""
    value = summary.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return default
    value = float(value)
    return value if math.isfinite(value) else default


def fmt(value, spec=".3g", unit=""):
    """Format a number (with ``unit`` appended), or "n/a" for None."""
    return "n/a" if value is None else format(value, spec) + unit


def run_title(summary):
    """One line naming the abrasion time, N_d and N_bj of the run."""
    return (f"abrasion time {fmt(number(summary, 'abrasion_time'), '.0f', ' T')}, "
            f"N_d = {fmt(number(summary, 'n_detached'), '.0f')}, "
            f"N_bj = {fmt(number(summary, 'n_broken'), '.0f')}")


# --------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------


def save(fig, path):
    """Write ``fig`` to ``path`` and close it."""
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_damage_vs_time(series, summary, path):
    """Fig. 7: N_d and N_bj against abrasion time (two y axes)."""
    fig, ax_d = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    ax_b = ax_d.twinx()
    t = series["t"]
    line_d, = ax_d.plot(t, series["detached"], color="tab:blue",
                        label="N_d (detached particles)")
    line_b, = ax_b.plot(t, series["broken"], color="tab:red",
                        label="N_bj (broken joints)")
    ax_d.set_xlabel("abrasion time (T)" if series["abraded"]
                    else "time (T) (no abrasion stage)")
    ax_d.set_ylabel("N_d, detached particles", color="tab:blue")
    ax_b.set_ylabel("N_bj, broken joints", color="tab:red")
    ax_d.tick_params(axis="y", colors="tab:blue")
    ax_b.tick_params(axis="y", colors="tab:red")
    ax_d.set_ylim(bottom=0)
    ax_b.set_ylim(bottom=0)
    ax_d.grid(alpha=0.3)
    ax_d.legend(handles=[line_d, line_b], loc="upper left")
    ax_d.set_title(f"Damage against time — {run_title(summary)}")
    return save(fig, path)


def plot_broken_vs_detached(series, summary, path):
    """Fig. 8: N_bj against N_d, with the ideal line N_bj = j N_d."""
    j = number(summary, "joints_per_particle", DEFAULT_JOINTS_PER_PARTICLE)
    fig, ax = plt.subplots(figsize=(6.4, 5.2), layout="constrained")
    nd = series["detached"]
    ax.plot(nd, series["broken"], color="tab:red", marker=".", markersize=3,
            label="simulation")
    nd_max = float(nd.max()) if len(nd) else 1.0
    xs = np.array([0.0, max(nd_max, 1.0)])
    ax.plot(xs, j * xs, "k--", label=f"ideal: N_bj = j N_d (j = {j:.3g})")
    ax.set_xlabel("N_d, detached particles")
    ax.set_ylabel("N_bj, broken joints")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title(f"Broken joints against detached particles\n{run_title(summary)}")
    return save(fig, path)


def decay_amplitude(h, rho, decay_length):
    """Least-squares A of ln rho = ln A - h / decay_length on rho > 0 bins."""
    pos = rho > 0
    if not pos.any():
        return None
    return float(np.exp(np.mean(np.log(rho[pos]) + h[pos] / decay_length)))


def draw_density_profiles(ax, prof, summary):
    """Left panel (Fig. 9): densities against h, extents and bulk marked."""
    h = prof["h"]
    ax.plot(h, prof["particle_density"], "o-", color="tab:blue",
            label="1: attached particles")
    roughness = number(summary, "roughness_thickness")
    ssd = number(summary, "ssd_thickness")
    bulk = number(summary, "bulk_density")
    if bulk is not None:
        ax.axhline(bulk, color="tab:blue", ls=":", label=f"bulk density {bulk:.3g}")
    if roughness is not None:
        ax.axvline(roughness, color="tab:green", ls="-.",
                   label=f"roughness ({roughness:.3g})")
        if ssd is not None:
            ax.axvline(roughness + ssd, color="tab:purple", ls="--",
                       label=f"SSD extent ({roughness + ssd:.3g})")
    surface = number(summary, "mean_surface")
    if surface is not None:
        # the Gibbs surface, and the depth above which 90 % of the cracks lie
        ax.axvline(surface, color="tab:gray", ls="-",
                   label=f"mean surface h_s ({surface:.3g})")
        p90 = number(summary, "crack_depth_p90")
        if p90 is not None:
            ax.axvline(surface + p90, color="tab:brown", ls=":",
                       label=f"90 % of cracks at h < {surface + p90:.3g}")
    ax.set_xlabel("height h (R)")
    ax.set_ylabel("particle density (1/R³)", color="tab:blue")
    ax.tick_params(axis="y", colors="tab:blue")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)

    # Joint densities on their own axis: the lowest bin collects every broken
    # joint below the surface and would flatten the particle curve.
    ax_j = ax.twinx()
    ax_j.plot(h, prof["broken_density"], "s-", color="tab:red",
              label="2: broken joints")
    if prof["crack_density"] is not None:
        ax_j.plot(h, prof["crack_density"], "^-", color="tab:orange",
                  label="cracks")
    ax_j.set_ylabel("broken-joint / crack density (1/R³)", color="tab:red")
    ax_j.tick_params(axis="y", colors="tab:red")
    ax_j.set_ylim(bottom=0)

    # One legend for both axes, below the panel, clear of the curves.
    handles = ax.get_legend_handles_labels()[0] + ax_j.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14),
              ncol=3, fontsize="small")
    ax.set_title("Depth profiles (Fig. 9)")


def draw_decay(ax, prof, summary):
    """Right panel (Fig. 10): broken-joint density, log axis, with the fit."""
    h, rho = prof["h"], prof["broken_density"]
    pos = rho > 0
    ax.semilogy(h[pos], rho[pos], "s", color="tab:red",
                label="broken-joint density")
    decay = number(summary, "decay_length")
    if decay is not None and decay > 0 and pos.any():
        amp = decay_amplitude(h, rho, decay)
        hs = np.linspace(h[pos].min(), h[pos].max(), 200)
        r2 = number(summary, "decay_fit_r2")
        ax.semilogy(hs, amp * np.exp(-hs / decay), "k--",
                    label=(f"fit: {amp:.3g} exp(-h / {decay:.3g}), "
                           f"R² = {fmt(r2, '.2f')}"))
    ml = number(summary, "decay_length_ml")
    if ml is not None and ml > 0 and pos.any():
        # the maximum-likelihood amplitude: the model holds as many broken joints as the
        # profile, over every bin (src/analysis/profiles.rs, exp_ml)
        amp = rho.sum() / np.exp(-h / ml).sum()
        hs = np.linspace(h.min(), h.max(), 200)
        se = number(summary, "decay_length_ml_se")
        ax.semilogy(hs, amp * np.exp(-hs / ml), ":", color="tab:blue",
                    label=(f"maximum likelihood: λ = {ml:.3g}"
                           f" ± {fmt(se, '.2g')}"))
    sub = number(summary, "ssd_decay_length")
    rough = number(summary, "roughness_thickness")
    if sub is not None and sub > 0 and rough is not None:
        # the sub-surface fit, over the bins from h_r up (summary key ssd_decay_length)
        sel = pos & (h >= rough)
        if sel.any():
            amp = decay_amplitude(h[sel], rho[sel], sub)
            hs = np.linspace(h[sel].min(), h[sel].max(), 200)
            r2 = number(summary, "ssd_decay_fit_r2")
            ax.semilogy(hs, amp * np.exp(-hs / sub), "-.", color="tab:green",
                        label=(f"fit from h_r = {rough:.3g}: λ = {sub:.3g}, "
                               f"R² = {fmt(r2, '.2f')}"))
    if decay is None or decay <= 0 or not pos.any():
        what = ("no exponential fit from h = 0 (decay_length null)" if pos.any()
                else "no exponential fit (no bin with broken joints)")
        ax.text(0.5, 0.5, what,
                transform=ax.transAxes, ha="center", fontsize="small")
    ax.set_xlabel("height h (R)")
    ax.set_ylabel("broken-joint density (1/R³)")
    if len(h):
        pad = 0.5 * (h[1] - h[0]) if len(h) > 1 else 0.5
        ax.set_xlim(h.min() - pad, h.max() + pad)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title("Broken-joint density, semi-log (Fig. 10)")


def plot_profiles(prof, summary, path):
    """Figs. 9 and 10 side by side."""
    fig, (ax_l, ax_r) = plt.subplots(1, 2, figsize=(13, 5.2),
                                     layout="constrained")
    draw_density_profiles(ax_l, prof, summary)
    draw_decay(ax_r, prof, summary)
    fig.suptitle(run_title(summary))
    return save(fig, path)


# --------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------


def text_summary(summary):
    """The short text summary printed after the file names."""
    rough = number(summary, "roughness_thickness")
    ssd = number(summary, "ssd_thickness")
    return "\n".join([
        f"abrasion time   {fmt(number(summary, 'abrasion_time'), '.1f', ' T')}",
        f"N_d (detached)  {fmt(number(summary, 'n_detached'), '.0f')}",
        f"N_bj (broken)   {fmt(number(summary, 'n_broken'), '.0f')}",
        f"cracks          {fmt(number(summary, 'n_cracks'), '.0f')}",
        f"roughness       {fmt(rough, '.2f', ' R')}",
        f"SSD thickness   {fmt(ssd, '.2f', ' R')}",
        f"mean surface    {fmt(number(summary, 'mean_surface'), '.2f', ' R')}",
        f"crack depth p90 {fmt(number(summary, 'crack_depth_p90'), '.2f', ' R')} below it",
        f"decay length    {fmt(number(summary, 'decay_length'), '.2f', ' R')}"
        f" (R² {fmt(number(summary, 'decay_fit_r2'), '.2f')})",
        f"decay length ML {fmt(number(summary, 'decay_length_ml'), '.2f', ' R')}"
        f" ± {fmt(number(summary, 'decay_length_ml_se'), '.2f')}",
        f"from h_r up     {fmt(number(summary, 'ssd_decay_length'), '.2f', ' R')}"
        f" (R² {fmt(number(summary, 'ssd_decay_fit_r2'), '.2f')});"
        f" ML {fmt(number(summary, 'ssd_decay_length_ml'), '.2f', ' R')}"
        f" ± {fmt(number(summary, 'ssd_decay_length_ml_se'), '.2f')}",
    ])


def parse_args(argv):
    """Command-line arguments."""
    p = argparse.ArgumentParser(
        description="Plot damage growth and depth profiles of one ssdem run.")
    p.add_argument("workdir", help="folder with abrade.h5, analyze.h5, summary.json")
    p.add_argument("--abrade", default="abrade.h5", help="abrade stage file")
    p.add_argument("--analyze", default="analyze.h5", help="analyze stage file")
    p.add_argument("--summary", default="summary.json", help="analysis summary")
    p.add_argument("--out", default=None, help="output folder (default WORKDIR)")
    return p.parse_args(argv)


def main(argv=None):
    """Read the inputs, write the three figures, print paths and summary."""
    args = parse_args(argv)
    inside = lambda name: os.path.join(args.workdir, name)  # noqa: E731
    out = args.out if args.out is not None else args.workdir
    try:
        if not os.path.isdir(args.workdir):
            raise InputError(f"{args.workdir}: no such directory")
        series = read_series(inside(args.abrade))
        prof = read_profiles(inside(args.analyze))
        summary = read_summary(inside(args.summary))
        os.makedirs(out, exist_ok=True)
        paths = [
            plot_damage_vs_time(series, summary,
                                os.path.join(out, "damage_vs_time.png")),
            plot_broken_vs_detached(series, summary,
                                    os.path.join(out, "broken_vs_detached.png")),
            plot_profiles(prof, summary, os.path.join(out, "profiles.png")),
        ]
    except InputError as e:
        print(f"plot_run: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # unreadable HDF5, unwritable output folder, ...
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"plot_run: error: {where}{e.strerror or e}", file=sys.stderr)
        return 1
    for path in paths:
        print(path)
    print(text_summary(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
