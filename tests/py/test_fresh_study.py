#!/usr/bin/env python3
"""scripts/fresh_study.py keeps its study a single look (docs/accuracy.md §6i).

It must print no metric before all 140 samples are archived, must archive exactly the
samples that ran, in the fixed order, must refuse a summary of another state or seed, and
at the one look must give each metric's interval by abraded_study's arithmetic. `run` is
driven here by a stand-in for ssdem that writes a sample's summary where `ssdem run` would.
Run by tests/paper_scripts.rs (or directly: python3 tests/py/test_fresh_study.py).
"""

import json
import os
import stat
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
sys.path.insert(0, SCRIPTS)
import abraded_study as ab  # noqa: E402
import domain_study as ds  # noqa: E402
import fresh_study as fs  # noqa: E402

SCRIPT = os.path.abspath(os.path.join(SCRIPTS, "fresh_study.py"))


def summary(rng, t, abraded=168):
    """A sample's summary with the four metrics drawn around a thickness-dependent mean."""
    area = fs.SIDE * fs.SIDE
    return {"n_abraded": abraded, "at": {"point": "abraded_168", "exact": True, "source": "milestone"},
            "velocity": 0.01, "pressure": 7e-06,
            "n_broken": float(rng.normal(0.66 + t * 1e-4, 0.07)) * area,
            "n_cracks": float(rng.normal(0.45, 0.07)) * area, "decay_length_ml": float(rng.normal(2.4, 0.3)),
            "crack_depth_p90": float(rng.normal(3.9, 0.4))}


def fill(archive, seeds_by_t, rng):
    for t, seeds in seeds_by_t.items():
        for s in seeds:
            fs.write_json(fs.archived_path(archive, t, s), summary(rng, t))


def cli(*args, cwd=None):
    p = subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True, cwd=cwd)
    return p.returncode, p.stdout + p.stderr


SEEDS = list(range(101, 101 + fs.N))


def test_no_metric_before_the_study_is_complete():
    """With one sample short at either thickness, `status` and `verdict` print counts and
    no metric."""
    rng = np.random.default_rng(1)
    for short, last in ((70, "70:170"), (30, "30:170")):
        with tempfile.TemporaryDirectory() as d:
            archive, work = os.path.join(d, "archive"), os.path.join(d, "work")
            fill(archive, {t: SEEDS[:-1] if t == short else SEEDS for t in (30, 70)}, rng)
            for cmd in ("status", "verdict"):
                rc, out = cli(cmd, "--archive", archive, "--work", work)
                assert "69 of 70" in out and last in out, out
                assert "%" not in out and "metric" not in out, out
                assert (rc != 0) == (cmd == "verdict"), (cmd, rc, out)
            assert "verdict refused" in cli("verdict", "--archive", archive, "--work", work)[1]


def test_the_look_uses_the_studys_arithmetic():
    """Complete, the verdict prints the four metrics with abraded_study.difference's
    intervals and counts those within 10 %."""
    rng = np.random.default_rng(2)
    with tempfile.TemporaryDirectory() as d:
        archive = os.path.join(d, "archive")
        fill(archive, {30: SEEDS, 70: SEEDS}, rng)
        got = fs.collect(os.path.join(d, "work"), archive)
        text = fs.verdict(archive, got)
        a = [got[30][s] for s in SEEDS]
        b = [got[70][s] for s in SEEDS]
        passed = 0
        for key, label, per_area in ds.METRICS:
            if key not in ab.FIGURE_METRICS:
                continue
            rel, lo, hi = ab.difference(ab.values(a, key, per_area, 48), ab.values(b, key, per_area, 48))
            row = f"| {label} | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {ab.within_10(lo, hi)} | 70 / 70 |"
            assert row in text, (row, text)
            passed += ab.within_10(lo, hi) == "yes"
        assert f"{passed} of 4 metrics within 10 %" in text, text
        assert "70 against 70" in text, text
        assert "seeds failed and replaced by the next: 30 thick: none; 70 thick: none" in text, text


def test_summaries_of_another_state_or_scene_are_refused():
    """A milestone reached a few spheres past 168 is the state (n_abraded 171); a summary at
    another state, below 168, or of another velocity is refused by name."""
    rng = np.random.default_rng(3)
    with tempfile.TemporaryDirectory() as d:
        archive, work = os.path.join(d, "archive"), os.path.join(d, "work")
        path = fs.archived_path(archive, 30, 101)
        fs.write_json(path, summary(rng, 30, abraded=171))
        rc, out = cli("status", "--archive", archive, "--work", work)
        assert rc == 0 and "1 of 70" in out, out
        for change, said in (({"at": {"point": "abraded_229", "exact": True}}, "at.point is 'abraded_229'"),
                             ({"at": {"point": "abraded_168", "exact": False}}, "at.exact is False"),
                             ({"n_abraded": 160}, "n_abraded is 160, expected at least 168"),
                             ({"velocity": 0.1}, "velocity is 0.1, expected 0.01")):
            fs.write_json(path, {**summary(rng, 30), **change})
            rc, out = cli("status", "--archive", archive, "--work", work)
            assert rc != 0 and "seed101.json: " + said in out, (said, out)


def test_an_archived_summary_is_written_once():
    """A new run of an archived sample must give the same summary (the binary that ran it
    aside), or the study stops."""
    rng = np.random.default_rng(4)
    with tempfile.TemporaryDirectory() as d:
        archive, work = os.path.join(d, "archive"), os.path.join(d, "work")
        s = summary(rng, 70)
        fs.write_json(fs.summary_path(work, 70, 101), s)
        fs.collect(work, archive)
        kept = json.load(open(fs.archived_path(archive, 70, 101)))
        open(os.path.join(os.path.dirname(fs.summary_path(work, 70, 101)), "study_binary.txt"), "w").write("abc\n")
        fs.collect(work, archive)
        assert json.load(open(fs.archived_path(archive, 70, 101))) == kept
        fs.write_json(fs.summary_path(work, 70, 101), {**s, "n_cracks": s["n_cracks"] + 1})
        rc, out = cli("status", "--archive", archive, "--work", work)
        assert rc != 0 and "differs from a new run's" in out, out


def test_timings_print_steps_and_rates_only():
    """`timings` reads each archived sample's stage lines for their steps and rates, and
    prints nothing else of them (the abrasion's line holds the sample's metrics)."""
    rng = np.random.default_rng(5)
    with tempfile.TemporaryDirectory() as d:
        archive, work = os.path.join(d, "archive"), os.path.join(d, "work")
        fill(archive, {30: [101]}, rng)
        log = fs.log_path(work, 30, 101)
        os.makedirs(os.path.dirname(log))
        open(log, "w").write(
            "sinter: 200000 steps (jammed ...); 20000 joints, 5.5 joints per particle; 6.1e6 particle-steps/s (this run's 36000 steps) -> s.h5\n"
            "compact: 100000 steps, NOT at rest ...; 3 joints broke; 5.7e6 particle-steps/s -> c.h5\n"
            "abrade: 17777 steps to abrasion time 1777.7 (tool travel 17.78); detached 222 (+168; 168 by the abrasion), "
            "broken joints 1234 (+1234); 5.3e6 particle-steps/s -> a.h5\n"
            "analyze: N_bj 1234, cracks 987, decay length 2.46\n")
        rc, out = cli("timings", "--archive", archive, "--work", work)
        assert rc == 0 and "| 30:101 | 200000 | 6.1e6 (this run's 36000 steps) | 100000 | 5.7e6 | 5.3e6 |" in out, out
        assert all(x not in out for x in ("1234", "987", "2.46", "17777", "1777")), out


FAKE = """#!{python}
import json, os, sys
a = sys.argv[1:]
seed, wd = int(a[a.index("--seed") + 1]), a[a.index("--workdir") + 1]
t = int(wd[-2:])
open({log!r}, "a").write(f"{{t}} {{seed}} {{os.path.basename(sys.argv[0])}} " + " ".join(a[1:]) + "\\n")
# what this sample does at its k-th call: ok, fail, interrupt, busy or short (no state 168)
plan = json.load(open({plan!r})).get(f"{{t}}:{{seed}}", ["ok"])
calls = os.path.join({calls!r}, f"{{t}}-{{seed}}")
k = int(open(calls).read()) if os.path.exists(calls) else 0
open(calls, "w").write(str(k + 1))
what = plan[min(k, len(plan) - 1)]
print("broken joints per R2: 0.6789")  # what ssdem run prints: the driver must not repeat it
if what == "fail":
    sys.exit(1)
if what == "interrupt":
    print("ssdem: error: sinter: interrupted at step 5; checkpoint written")
    sys.exit(1)
if what == "busy":
    print("ssdem: error: x.h5: another ssdem (pid 7) is writing this output")
    sys.exit(1)
d = os.path.join(wd, f"seed{{seed}}")
os.makedirs(d, exist_ok=True)
s = {{"n_abraded": 100 if what == "short" else 168, "at": {{"point": "abraded_168", "exact": True}},
      "velocity": 0.01, "pressure": 7e-06}}
json.dump(s, open(os.path.join(d, "at_abraded_168.json"), "w"))
"""


def fake_ssdem(d, plan):
    """A stand-in for ssdem that follows `plan` ({"T:SEED": [what at call 1, 2, ...]}) and
    logs its calls (thickness, seed, binary name, arguments) to d/calls."""
    log, counts = os.path.join(d, "calls"), os.path.join(d, "counts")
    os.makedirs(counts, exist_ok=True)
    json.dump(plan, open(os.path.join(d, "plan.json"), "w"))
    fake = os.path.join(d, "ssdem")
    open(fake, "w").write(FAKE.format(python=sys.executable, log=log, plan=os.path.join(d, "plan.json"), calls=counts))
    os.chmod(fake, os.stat(fake).st_mode | stat.S_IEXEC)
    return fake, log


def calls(log):
    return [(int(c.split()[0]), int(c.split()[1])) for c in open(log).read().split("\n")[:-1]]


def test_run_takes_the_fixed_order_and_archives_what_ran():
    """`run --max 6 --jobs 2` starts the first six unarchived samples of the fixed order with
    one thread each, from a copy of the binary, from a relative work directory, and archives
    those that end well; it never repeats what ssdem printed; a sample that fails twice, or
    ends without the state, is recorded and the next seed takes its place; an interrupted or
    busy one is not counted as failed; a second run is refused while one holds the study."""
    with tempfile.TemporaryDirectory() as d:
        archive = os.path.join(d, "archive")
        fake, log = fake_ssdem(d, {"30:102": ["fail"], "30:103": ["interrupt"], "70:103": ["short"],
                                    "70:102": ["busy"]})
        rc, out = cli("run", "--max", "6", "--jobs", "2", "--ssdem", fake, "--archive", archive, "--work", "w", cwd=d)
        assert rc == 0, out
        assert "0.6789" not in out, out
        lines = open(log).read().split("\n")[:-1]
        assert all("--threads 1" in c and " fresh_study_ssdem " in c for c in lines), lines
        assert sorted(calls(log)) == [(30, 101), (30, 102), (30, 102), (30, 103), (70, 101), (70, 102), (70, 103)]
        assert "30:102 failed twice" in out and "30:103 interrupted" in out and "70:102 busy" in out, out
        assert "70:103 ended without the state" in out, out
        assert "30 thick (fresh48t30): 1 of 70 samples archived, 1 failed" in out, out
        assert "70 thick (fresh48t70): 1 of 70 samples archived, 1 failed" in out, out
        assert fs.seeds(archive, 30) == [s for s in range(101, 172) if s != 102]
        assert fs.seeds(archive, 70) == [s for s in range(101, 172) if s != 103]
        assert not os.path.exists(fs.tries_path(archive, 30, 103)) and not os.path.exists(fs.tries_path(archive, 70, 102))
        assert os.path.exists(os.path.join(d, "w", "fresh48t70", "seed101", "run.log"))
        with open(os.path.join(d, "w", "fresh_study.lock"), "w") as held:
            import fcntl
            fcntl.flock(held, fcntl.LOCK_EX)
            rc, out = cli("run", "--max", "1", "--ssdem", fake, "--archive", archive, "--work", "w", cwd=d)
            assert rc != 0 and "another fresh_study.py run holds the study" in out, out


def test_failures_count_across_runs_and_only_this_runs_output():
    """A sample interrupted once, then failing, is a failure although its log still says
    "interrupted" from before; one failure in each of two invocations makes it fail twice;
    a retry is made whatever --max."""
    with tempfile.TemporaryDirectory() as d:
        archive, work = os.path.join(d, "archive"), os.path.join(d, "work")
        fake, log = fake_ssdem(d, {"70:101": ["interrupt", "fail", "ok"], "30:101": ["fail", "interrupt", "fail"]})
        # 70:101 interrupted; 30:101 fails, is retried (--max 2 does not count it) and interrupted
        out = cli("run", "--max", "2", "--jobs", "1", "--ssdem", fake, "--archive", archive, "--work", work)[1]
        assert "70:101 interrupted" in out and "30:101 failed (exit status 1" in out and "30:101 interrupted" in out, out
        assert json.load(open(fs.tries_path(archive, 30, 101)))["failures"] == 1
        # now 70:101 fails (its log holds the earlier "interrupted") and is retried, and 30:101's
        # second failure, in another invocation, records it as failed
        out = cli("run", "--max", "2", "--jobs", "1", "--ssdem", fake, "--archive", archive, "--work", work)[1]
        assert "70:101 failed (exit status 1" in out and "70:101 archived" in out, out
        assert "30:101 failed twice" in out, out
        assert 101 not in fs.seeds(archive, 30) and fs.seeds(archive, 30)[-1] == 171


if __name__ == "__main__":
    for name, fn in list(globals().items()):
        if name.startswith("test_"):
            fn()
            print(f"{name}: ok")
