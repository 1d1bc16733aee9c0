#!/usr/bin/env python3
"""Speed against accuracy on real abrasion runs (docs/accuracy.md, charts 1a-1d).

    python scripts/accuracy_study.py base      # the LayerOfLittle sample: generate, sinter, compact
    python scripts/accuracy_study.py dt        # abrasion at dt/T from 0.02 upward
    python scripts/accuracy_study.py dt_ensemble  # five perturbed twins per dt: mean and spread
    python scripts/accuracy_study.py scatter   # the chaotic noise floor: four negligibly perturbed twins
    python scripts/accuracy_study.py velocity  # V̄ from 3e-4 to 1e-1 over the same tool travel (20 R)
    python scripts/accuracy_study.py skin      # neighbour skin against speed (and bits)
    python scripts/accuracy_study.py domain    # lx = ly in {16, 24, 32, 48} x two thicknesses
    python scripts/accuracy_study.py twins     # perturbed twins for the velocity and domain charts
    python scripts/accuracy_study.py more      # 32 x 32 at thickness 30 (the default) and V̄ = 3e-4 twins
    python scripts/accuracy_study.py plot      # the PNGs from the CSVs
    python scripts/accuracy_study.py all

Every run is a real `ssdem` command (target/release/ssdem); results go to data/accuracy/*.csv
and docs/figures/accuracy_*.png, work files to work/accuracy/. The sample is a 24 x 24 first
body 16 thick with the paper's LayerOfLittle abrasive density (22 plates of d = 2 on 576 R²,
as 39 on 1024), P̄ = 7e-6.
"""
import csv
import json
import os
import subprocess
import sys
import time

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SSDEM = os.path.join(ROOT, "target", "release", "ssdem")
WORK = os.path.join(ROOT, "work", "accuracy")
DATA = os.path.join(ROOT, "data", "accuracy")
FIG = os.path.join(ROOT, "docs", "figures")
TRAVEL = 20.0  # tool travel of the dt and skin runs, in R

SCENE = {
    "seed": 11,
    "domain": {"lx": 24.0, "ly": 24.0},
    # the committed data/accuracy runs numbered the spheres in insertion order
    "silica": {"thickness": 16.0, "order": "insertion"},
    "abrasive": {"grains": 22, "sphere_diameter": 2.0, "spheres_per_grain": 4},
    "abrade": {"pressure": 7e-6, "velocity": 1e-2},
    # and sintered with the unloading checked every 50 steps (sinter.unload_check_every)
    "sinter": {"drag": 0.1, "unload_check_every": 50},
    "compact": {"max_steps": 400000},
    "output": {"frame_every": 0},
}


def ssdem(*args):
    """Runs ssdem; returns (ok, wall seconds, stderr)."""
    t = time.time()
    p = subprocess.run([SSDEM, *map(str, args)], capture_output=True, text=True)
    return p.returncode == 0, time.time() - t, p.stderr


def must(*args):
    ok, s, err = ssdem(*args)
    if not ok:
        sys.exit(f"ssdem {' '.join(map(str, args))} failed:\n{err}")
    return s


def sample(name, scene):
    """generate -> sinter -> compact into work/accuracy/NAME/; returns (compact.h5, seconds)."""
    d = os.path.join(WORK, name)
    os.makedirs(d, exist_ok=True)
    c = os.path.join(d, "compact.h5")
    # a sample is kept only once its compaction came to rest under this scene (one made
    # before docs/accuracy.md §6j ended still falling): otherwise it is made again
    if os.path.exists(c) and at_rest(c) and json.load(open(os.path.join(d, "scene.json"))) == scene:
        return c, 0.0
    cfg = os.path.join(d, "scene.json")
    json.dump(scene, open(cfg, "w"), indent=1)
    s = must("generate", "--config", cfg, "-o", os.path.join(d, "generate.h5"), "--force")
    s += must("sinter", os.path.join(d, "generate.h5"), "-o", os.path.join(d, "sinter.h5"), "--quiet", "--force")
    s += must("compact", os.path.join(d, "sinter.h5"), "-o", c, "--quiet", "--force")
    if not at_rest(c):
        sys.exit(f"{c}: the compaction did not come to rest (raise compact.max_steps in SCENE)")
    return c, s


def at_rest(compact):
    """Whether a compact output's rest test held (`/ssdem/state` attribute compact_calm)."""
    with h5py.File(compact, "r") as h:
        return int(h["ssdem/state"].attrs.get("compact_calm", 0)) >= 3


def abrade_and_analyze(inp, out, *extra):
    """abrade then analyze; returns (summary dict or None, abrade seconds, stderr)."""
    ok, s, err = ssdem("abrade", inp, "-o", out, "--quiet", "--force", *extra)
    if not ok and "NOT at rest" in err:
        # a refused start is no instability of the method under study
        sys.exit(f"ssdem abrade {inp} was refused:\n{err}")
    if not ok:
        return None, s, err
    summ = out.replace(".h5", ".json")
    must("analyze", out, "-o", out.replace(".h5", ".an.h5"), "--json", summ, "--force")
    return json.load(open(summ)), s, err


def write(name, rows):
    os.makedirs(DATA, exist_ok=True)
    path = os.path.join(DATA, name)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print(f"{path}: {len(rows)} rows")


METRICS = ("n_broken", "n_detached", "ssd_thickness", "decay_length", "roughness_thickness")


def metrics(s):
    return {k: s.get(k) if s else None for k in METRICS}


def study_dt():
    base, _ = sample("base", SCENE)
    rows = []
    for dt in (0.02, 0.05, 0.1, 0.15, 0.2, 0.3):
        out = os.path.join(WORK, "base", f"dt{dt}.h5")
        s, sec, err = abrade_and_analyze(base, out, "--set", f"integration.dt={dt}", "--until-time", TRAVEL / 1e-2)
        row = {"dt": dt, "seconds": round(sec, 2), "stable": int(s is not None), **metrics(s)}
        if s is None:
            row["note"] = err.strip().splitlines()[-1][:160]
        print(row)
        rows.append(row)
    for r in rows:
        r.setdefault("note", "")
    write("dt_abrasion.csv", rows)


def study_scatter():
    """The chaotic noise floor: dt = 0.1 runs perturbed by a negligible adhesion (1e-15..),
    stopped at the same tool travel, then at the same number of detached particles (100)."""
    base, _ = sample("base", SCENE)
    rows = []
    for stop, arg in (("travel", ["--until-time", TRAVEL / 1e-2]), ("detached", ["--until-detached", 100])):
        for k, gamma in enumerate((1e-15, 2e-15, 3e-15, 4e-15)):
            out = os.path.join(WORK, "base", f"twin_{stop}{k}.h5")
            s, sec, err = abrade_and_analyze(base, out, "--set", f"contact.adhesion={gamma}", *arg)
            rows.append({"stop": stop, "adhesion": gamma, "seconds": round(sec, 2), **metrics(s)})
            print(rows[-1])
    write("scatter.csv", rows)


def study_dt_ensemble():
    """Five negligibly perturbed twins per dt: the ensemble mean and spread of each metric."""
    base, _ = sample("base", SCENE)
    rows = []
    for dt in (0.02, 0.05, 0.1, 0.15):
        for k in range(1, 6):
            out = os.path.join(WORK, "base", f"ens_dt{dt}_{k}.h5")
            s, sec, err = abrade_and_analyze(base, out, "--set", f"integration.dt={dt}", "--set", f"contact.adhesion={k}e-15",
                                             "--until-time", TRAVEL / 1e-2)
            rows.append({"dt": dt, "twin": k, "seconds": round(sec, 2), **metrics(s)})
            print(rows[-1])
    write("dt_ensemble.csv", rows)


def study_twins():
    """Perturbed twins for the velocity and domain charts: 3 per V̄ (1e-3 .. 1e-1) on the base
    sample, 4 per domain size at thickness 16 (same samples as `domain`)."""
    base, _ = sample("base", SCENE)
    rows = []
    for v in (1e-3, 3e-3, 1e-2, 3e-2, 1e-1):
        for k in range(1, 4):
            out = os.path.join(WORK, "base", f"vtwin{v}_{k}.h5")
            s, sec, err = abrade_and_analyze(base, out, "--set", f"abrade.velocity={v}", "--set", f"contact.adhesion={k}e-15",
                                             "--until-time", TRAVEL / v)
            rows.append({"study": "velocity", "value": v, "twin": k, "seconds": round(sec, 2), **metrics(s)})
            print(rows[-1])
    for l in (16, 24, 32, 48):
        c = os.path.join(WORK, f"L{l}_h16", "compact.h5")
        if not os.path.exists(c):
            continue
        for k in range(1, 5):
            out = os.path.join(WORK, f"L{l}_h16", f"twin{k}.h5")
            s, sec, err = abrade_and_analyze(c, out, "--set", f"contact.adhesion={k}e-15", "--until-time", TRAVEL / 1e-2)
            rows.append({"study": "domain", "value": l, "twin": k, "seconds": round(sec, 2), **metrics(s)})
            print(rows[-1])
    write("twins.csv", rows)


def study_more():
    """The default's thickness (32 x 32 at 30 against 16, five twins each) and twins at the
    nominal V̄ = 3e-4."""
    rows = []
    scene = json.loads(json.dumps(SCENE))
    scene["domain"] = {"lx": 32.0, "ly": 32.0}
    scene["silica"]["thickness"] = 30.0
    scene["abrasive"]["grains"] = 39
    c, prep = sample("L32_h30", scene)
    for k in range(0, 5):
        out = os.path.join(WORK, "L32_h30", f"twin{k}.h5")
        s, sec, err = abrade_and_analyze(c, out, "--set", f"contact.adhesion={k}e-15", "--until-time", TRAVEL / 1e-2)
        rows.append({"study": "thickness30", "value": 32, "twin": k, "seconds": round(sec + (prep if k == 0 else 0), 2), **metrics(s)})
        print(rows[-1])
    base, _ = sample("base", SCENE)
    for k in range(1, 3):
        out = os.path.join(WORK, "base", f"vtwin0.0003_{k}.h5")
        s, sec, err = abrade_and_analyze(base, out, "--set", "abrade.velocity=3e-4", "--set", f"contact.adhesion={k}e-15",
                                         "--until-time", TRAVEL / 3e-4)
        rows.append({"study": "velocity", "value": 3e-4, "twin": k, "seconds": round(sec, 2), **metrics(s)})
        print(rows[-1])
    write("twins_more.csv", rows)


def study_velocity():
    base, _ = sample("base", SCENE)
    rows = []
    travel = TRAVEL  # 20 R: shorter travels measure only the grains' first engagement
    for v in (3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1):
        out = os.path.join(WORK, "base", f"v{v}.h5")
        s, sec, err = abrade_and_analyze(base, out, "--set", f"abrade.velocity={v}", "--until-time", travel / v)
        row = {"velocity": v, "travel": travel, "seconds": round(sec, 2), **metrics(s)}
        row["broken_per_travel"] = s["n_broken"] / travel if s else None
        row["detached_per_travel"] = s["n_detached"] / travel if s else None
        print(row)
        rows.append(row)
    write("velocity.csv", rows)


def state_bits(path):
    with h5py.File(path, "r") as f:
        return b"".join(f[f"ssdem/state/{k}"][...].tobytes() for k in ("position", "velocity", "angular_velocity"))


def study_skin():
    base, _ = sample("base", SCENE)
    rows = []
    ref = None
    for skin in (0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2):
        out = os.path.join(WORK, "base", f"skin{skin}.h5")
        ok, sec, err = ssdem("abrade", base, "-o", out, "--quiet", "--force", "--steps", 5000, "--set", f"integration.skin={skin}")
        if not ok:
            sys.exit(err)
        bits = state_bits(out)
        ref = ref or bits
        rows.append({"skin": skin, "seconds": round(sec, 3), "same_bits_as_first": int(bits == ref)})
        print(rows[-1])
    write("skin.csv", rows)


def study_domain():
    rows = []
    for thick in (10.0, 16.0):
        for l in (16.0, 24.0, 32.0, 48.0):
            scene = json.loads(json.dumps(SCENE))
            scene["domain"] = {"lx": l, "ly": l}
            scene["silica"]["thickness"] = thick
            scene["abrasive"]["grains"] = max(1, round(39 * l * l / 1024))
            name = f"L{int(l)}_h{int(thick)}"
            c, prep = sample(name, scene)
            out = os.path.join(WORK, name, "abrade.h5")
            s, sec, err = abrade_and_analyze(c, out, "--until-time", TRAVEL / 1e-2)
            area = l * l
            row = {"l": l, "thickness": thick, "prepare_seconds": round(prep, 1), "abrade_seconds": round(sec, 1), **metrics(s)}
            row["broken_per_area"] = s["n_broken"] / area if s else None
            row["detached_per_area"] = s["n_detached"] / area if s else None
            print(row)
            rows.append(row)
    write("domain.csv", rows)


def read(name):
    path = os.path.join(DATA, name)
    return list(csv.DictReader(open(path))) if os.path.exists(path) else []


def num(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return np.nan


def plot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(FIG, exist_ok=True)
    small = read("dt_small.csv")
    ab = read("dt_abrasion.csv")
    if small or ab:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        a = axes[0]
        for scene, style in (("impact", "o-"), ("block", "s-")):
            rs = [r for r in small if r["scene"] == scene and r["stable"] == "1"]
            a.loglog([num(r["dt"]) for r in rs], [num(r["error"]) for r in rs], style, label=scene)
        a.axvline(0.1, color="red", lw=0.8)
        a.set_xlabel("dt / T")
        a.set_ylabel("relative error")
        a.set_title("impact: restitution; block: position vs dt = 0.005")
        a.legend()
        a = axes[1]
        rs = [r for r in ab if r["stable"] == "1"]
        if rs:
            fine = rs[0]
            for k in ("n_broken", "n_detached", "ssd_thickness", "decay_length"):
                xs = [num(r["seconds"]) for r in rs]
                ys = [abs(num(r[k]) - num(fine[k])) / max(abs(num(fine[k])), 1e-12) for r in rs]
                a.plot(xs, ys, "o-", label=k)
                for r, x, y in zip(rs, xs, ys):
                    if k == "n_broken":
                        a.annotate(f"dt {r['dt']}", (x, y), fontsize=7)
            tw = [r for r in read("scatter.csv") if r.get("stop", "travel") == "travel"]
            if tw:
                spread = max(abs(num(r["n_broken"]) - num(fine["n_broken"])) / num(fine["n_broken"]) for r in tw)
                a.axhspan(0, spread, color="grey", alpha=0.2, label="twins' spread (N_bj), dt 0.1")
            a.set_xscale("log")
            a.set_xlabel("abrasion wall time (s, 2 cores)")
            a.set_ylabel(f"|metric − metric(dt = {fine['dt']})| / metric")
            a.set_title(f"LayerOfLittle abrasion, tool travel {TRAVEL:g} R")
            a.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(FIG, "accuracy_dt.png"), dpi=120)
    ens = read("dt_ensemble.csv")
    if ens:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4))
        dts = sorted({num(r["dt"]) for r in ens})
        for a, k in zip(axes, ("n_broken", "ssd_thickness", "decay_length")):
            mean, std = [], []
            for dt in dts:
                v = np.array([num(r[k]) for r in ens if num(r["dt"]) == dt])
                v = v[np.isfinite(v)]
                mean.append(v.mean() if len(v) else np.nan)
                std.append(v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else np.nan)
                a.plot([dt] * len(v), v, ".", color="grey")
            a.errorbar(dts, mean, yerr=std, fmt="o-", capsize=3, label="mean ± standard error (5 twins)")
            a.axvline(0.1, color="red", lw=0.8)
            a.axvline(0.119, color="orange", lw=0.8, ls="--", label="stability estimate")
            a.set_xlabel("dt / T")
            a.set_title(k)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"LayerOfLittle abrasion over {TRAVEL:g} R: five perturbed twins per dt")
        fig.tight_layout()
        fig.savefig(os.path.join(FIG, "accuracy_dt_ensemble.png"), dpi=120)
    vel = read("velocity.csv")
    if vel:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        v = [num(r["velocity"]) for r in vel]
        axes[0].loglog(v, [num(r["broken_per_travel"]) for r in vel], "o-", label="broken joints per R of travel")
        axes[0].loglog(v, [num(r["detached_per_travel"]) for r in vel], "s-", label="detached per R of travel")
        tw = [r for r in read("twins.csv") + read("twins_more.csv") if r["study"] == "velocity"]
        if tw:
            vs = sorted({num(r["value"]) for r in tw})
            m, e = [], []
            for x in vs:
                y = np.array([num(r["n_broken"]) / TRAVEL for r in tw if num(r["value"]) == x]
                             + [num(r["broken_per_travel"]) for r in vel if num(r["velocity"]) == x])
                m.append(y.mean())
                e.append(y.std(ddof=1) / np.sqrt(len(y)))
            axes[0].errorbar(vs, m, yerr=e, fmt="D-", color="k", capsize=3, label="N_bj per R, mean ± s.e. of 4 twins")
        axes[0].axvline(1e-2, color="red", lw=0.8)
        axes[0].set_xlabel("V̄ (eq. 16: δ̄_o = V̄ ≪ 1)")
        axes[0].legend(fontsize=8)
        axes[0].set_title("damage per unit tool travel")
        ax2 = axes[1]
        ax2.loglog(v, [num(r["seconds"]) for r in vel], "o-", color="k", label="wall time (s)")
        ax2.set_xlabel("V̄")
        ax2.set_ylabel("abrasion wall time (s)")
        ax3 = ax2.twinx()
        ax3.semilogx(v, [num(r["ssd_thickness"]) for r in vel], "s--", color="tab:red", label="SSD thickness")
        ax3.semilogx(v, [num(r["decay_length"]) for r in vel], "^--", color="tab:blue", label="decay length")
        ax3.set_ylabel("R")
        ax3.legend(fontsize=8, loc="upper center")
        ax2.set_title("cost and SSD metrics")
        fig.tight_layout()
        fig.savefig(os.path.join(FIG, "accuracy_velocity.png"), dpi=120)
    sk = read("skin.csv")
    if sk:
        fig, a = plt.subplots(figsize=(5.5, 4))
        a.plot([num(r["skin"]) for r in sk], [num(r["seconds"]) for r in sk], "o-")
        for r in sk:
            a.annotate("same bits" if r["same_bits_as_first"] == "1" else "DIFFERENT", (num(r["skin"]), num(r["seconds"])), fontsize=7)
        a.set_xlabel("Verlet skin (R)")
        a.set_ylabel("wall time of 5,000 abrasion steps (s)")
        a.set_title("neighbour skin: speed only, never a bit")
        fig.tight_layout()
        fig.savefig(os.path.join(FIG, "accuracy_skin.png"), dpi=120)
    dom = read("domain.csv")
    if dom:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for thick, style in (("10.0", "o-"), ("16.0", "s--")):
            rs = [r for r in dom if r["thickness"] == thick]
            l = [num(r["l"]) for r in rs]
            for k in ("ssd_thickness", "decay_length", "roughness_thickness"):
                axes[0].plot(l, [num(r[k]) for r in rs], style, label=f"{k}, h {thick}")
            axes[1].plot(l, [num(r["prepare_seconds"]) + num(r["abrade_seconds"]) for r in rs], style, label=f"h {thick}")
        tw = [r for r in read("twins.csv") if r["study"] == "domain"]
        if tw:
            ls = sorted({num(r["value"]) for r in tw})
            for k, c in (("ssd_thickness", "k"), ("decay_length", "tab:purple")):
                m, e = [], []
                for x in ls:
                    y = np.array([num(r[k]) for r in tw if num(r["value"]) == x]
                                 + [num(r[k]) for r in dom if num(r["l"]) == x and r["thickness"] == "16.0"])
                    y = y[np.isfinite(y)]
                    m.append(y.mean())
                    e.append(y.std(ddof=1) / np.sqrt(len(y)))
                axes[0].errorbar(ls, m, yerr=e, fmt="D-", color=c, capsize=3, label=f"{k}, h 16, mean ± s.e. of 5 twins")
        axes[0].set_xlabel("lx = ly (R)")
        axes[0].set_ylabel("R")
        axes[0].legend(fontsize=7)
        axes[0].set_title("SSD metrics against domain size")
        axes[1].set_xlabel("lx = ly (R)")
        axes[1].set_ylabel("wall time, all stages (s)")
        axes[1].legend()
        axes[1].set_title("cost")
        fig.tight_layout()
        fig.savefig(os.path.join(FIG, "accuracy_domain.png"), dpi=120)
    print("plots in", FIG)


def main():
    what = sys.argv[1] if len(sys.argv) > 1 else "all"
    steps = {"base": lambda: print(sample("base", SCENE)), "dt": study_dt, "dt_ensemble": study_dt_ensemble, "twins": study_twins, "more": study_more, "scatter": study_scatter, "velocity": study_velocity,
             "skin": study_skin, "domain": study_domain, "plot": plot}
    if what == "all":
        for k in ("base", "dt", "dt_ensemble", "scatter", "velocity", "skin", "domain", "twins", "more", "plot"):
            steps[k]()
    elif what in steps:
        steps[what]()
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
