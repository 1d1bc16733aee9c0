#!/usr/bin/env python3
"""The fresh single-look thickness study (issue 5, item 1d; docs/accuracy.md §6i).

The earlier thickness samples were looked at four times as they came in (§6h), so their
verdict had to widen its intervals for the looks, and only the broken joints per area passed.
This study is fixed before it runs, on samples no look has seen:

  - pipelines/fresh48t30.json and fresh48t70.json: 70 bodies 48 x 48 x 30 and 70 bodies
    48 x 48 x 70, bonded at one pressure, the scenes of domain48t30u1 and domain48t70u1 to
    the key, each abraded until it has itself detached 168 spheres;
  - the seeds of each thickness: the first 70 of 101, 102, ... 200 that have not failed. A
    sample fails when `ssdem run` exits with an error twice, the second time resuming from
    its checkpoint (counted across invocations in ARCHIVE/NAME/tries/), or when it ends
    without the state the study compares (its summary refused). An interrupted run, or one
    refused because another ssdem is writing its output, is not a failure. A failed sample
    is recorded (ARCHIVE/NAME/failed/seedS.json) and the next seed takes its place;
  - the four metrics of §6h's verdict at N_d - N_d0 = 168: broken joints per R², cracks per R²,
    the ML decay length and the crack depth p90 below h_s;
  - one look, once all 140 samples are in: the relative difference of 30 thick against 70,
    its two-sided 90 % interval (Welch, delta method: abraded_study.difference), and for
    each metric "within 10 %" when the whole interval lies inside ±10 %.

So that the look stays single, this script prints no metric before every sample is archived:
`status` counts the samples, `run` reports each sample's end by its exit status and log
file (`ssdem run` itself prints the metrics, so its output goes to that log only), and
`verdict` refuses until the count is complete. An archived summary is written once: a
later run of the same sample must give the same summary, or the script stops (a
reproducibility check). Each summary records the SHA-256 of the binary that ran it.

Commands:
  run [--jobs N] [--ssdem BIN] [--max K]
      runs the samples not yet archived, in the fixed order (the first seed at 70 then at
      30, the second seed, ...), N at a time on one thread each (`ssdem run PIPELINE --seed
      S`, which resumes a sample from its checkpoint), and archives each as it ends. The
      samples run a copy of BIN kept in the work directory, so a rebuild does not change the
      binary under them. One `run` at a time (a lock in the work directory). SIGINT, SIGTERM
      or SIGHUP stop it: the samples running are interrupted (they write their checkpoints)
      and none is counted as failed. A sample that does not reproduce its archived summary,
      or a thickness out of seeds, stops the whole study with an error;
  status
      archives the summaries already in the work directories, and prints the counts only;
  timings
      each archived sample's stages: steps and particle-steps/s, read from its run.log
      (the closing lines hold metrics too; only those numbers are printed, and not the
      abrasion's steps);
  verdict
      the one look (refused before all 140 samples are archived).

Options: --work DIR (default work/), --archive DIR (default data/accuracy/fresh_summaries).
Run: .venv/bin/python scripts/fresh_study.py status
"""

import argparse
import collections
import fcntl
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import abraded_study as ab  # noqa: E402
import domain_study as ds  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the study as fixed before it ran (docs/accuracy.md §6i): pipelines by thickness, the first
# seed and the samples per thickness, the box side, the state compared (N_d - N_d0), the
# reference thickness and the interval level
PIPELINES = {30: "fresh48t30", 70: "fresh48t70"}
FIRST_SEED = 101
N = 70
# the last seed the pipelines list: the study runs out of replacements past it
LAST_SEED = 200
SIDE = 48
ABRADED = 168
REFERENCE = 70
LEVEL = 0.90
# what every summary must say of its state and scene
STATE = {"point": f"abraded_{ABRADED}", "exact": True}
SCENE = {"velocity": 0.01, "pressure": 7e-06}
# what the study adds to a summary (left out when a rerun is compared with the archive)
BINARY = "study_binary_sha256"
# what `ssdem run` says when a signal stopped it (a checkpoint was written; not a failure)
INTERRUPTED = "interrupted at step"
# what it says when another ssdem is writing the output (an earlier run's child): busy, not
# a failure
BUSY = "is writing this output"


class Refused(ValueError):
    """A summary that is not the state and scene the study compares."""


class Differs(ValueError):
    """A new run of an archived sample that gave another summary."""


def summary_path(work, t, seed):
    """Where `ssdem run` writes a sample's analysis."""
    return os.path.join(work, PIPELINES[t], f"seed{seed}", f"at_abraded_{ABRADED}.json")


def archived_path(archive, t, seed):
    """Where the study keeps a sample's analysis."""
    return os.path.join(archive, PIPELINES[t], f"seed{seed}.json")


def failed_path(archive, t, seed):
    """Where the study records a sample that failed."""
    return os.path.join(archive, PIPELINES[t], "failed", f"seed{seed}.json")


def tries_path(archive, t, seed):
    """Where the study counts a sample's failed runs (so that "twice" spans invocations)."""
    return os.path.join(archive, PIPELINES[t], "tries", f"seed{seed}.json")


def log_path(work, t, seed):
    """Where `run` keeps a sample's output (it holds the sample's metrics)."""
    return os.path.join(work, PIPELINES[t], f"seed{seed}", "run.log")


def write_json(path, value, once=False):
    """Writes `value` to `path` as sorted JSON through a temporary file of its own; with
    `once`, only if `path` does not exist (FileExistsError otherwise, nothing written)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=os.path.basename(path) + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(value, indent=1, sort_keys=True) + "\n")
        if once:
            os.link(tmp, path)
        else:
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def checked(path):
    """A sample's summary, refused with the file and the field named when it is not the
    state and scene the study compares."""
    try:
        s = json.load(open(path))
    except (OSError, ValueError) as e:
        raise Refused(f"{path}: cannot be read as a summary ({e})")
    at = s.get("at") or {}
    for k, want in STATE.items():
        if at.get(k) != want:
            raise Refused(f"{path}: at.{k} is {at.get(k)!r}, expected {want!r} (the state §6i compares)")
    if not isinstance(s.get("n_abraded"), int) or s["n_abraded"] < ABRADED:
        raise Refused(f"{path}: n_abraded is {s.get('n_abraded')!r}, expected at least {ABRADED}")
    for k, want in SCENE.items():
        if s.get(k) != want:
            raise Refused(f"{path}: {k} is {s.get(k)!r}, expected {want!r} (the study's scene)")
    return s


def keep_once(path, summary):
    """Archives `summary` at `path` unless it is there; a different summary already there is
    refused (the same sample must give the same summary)."""
    if os.path.exists(path):
        old = {k: v for k, v in checked(path).items() if k != BINARY}
        new = {k: v for k, v in summary.items() if k != BINARY}
        if old != new:
            raise Differs(f"{path}: the archived summary differs from a new run's; the study expects the same bits")
        return
    try:
        write_json(path, summary, once=True)
    except FileExistsError:
        keep_once(path, summary)  # written meanwhile by another process: compare with it


def failed(archive, t):
    """The seeds of thickness t recorded as failed."""
    return {int(os.path.basename(f)[4:-5]) for f in glob.glob(os.path.join(archive, PIPELINES[t], "failed", "seed*.json"))}


def seeds(archive, t):
    """The study's seeds of thickness t: the first N of FIRST_SEED, FIRST_SEED + 1, ... that
    have not failed."""
    bad = failed(archive, t)
    got = [s for s in range(FIRST_SEED, LAST_SEED + 1) if s not in bad][:N]
    if len(got) < N:
        raise ValueError(f"{t} thick: {len(bad)} seeds failed, and the pipeline lists seeds up to {LAST_SEED} only: "
                         f"{N - len(got)} samples have no seed to replace them (§6i)")
    return got


def order(archive):
    """Every sample of the study, (thickness, seed), in the order `run` takes them: both
    thicknesses grow together, so that an interrupted study stays balanced."""
    by_t = {t: seeds(archive, t) for t in PIPELINES}
    return [(t, by_t[t][i]) for i in range(N) for t in (REFERENCE, 30)]


def archive_from(work, archive, t, seed):
    """Archives a finished sample of the work directory, with the binary that ran it."""
    s = checked(summary_path(work, t, seed))
    binary = os.path.join(os.path.dirname(summary_path(work, t, seed)), "study_binary.txt")
    if os.path.exists(binary):
        s[BINARY] = sorted(set(open(binary).read().split()))
    keep_once(archived_path(archive, t, seed), s)


def collect(work, archive):
    """Archives every finished sample of the study found in `work`, and returns
    {thickness: {seed: summary}} of the archive, checked."""
    for t in PIPELINES:
        for seed in seeds(archive, t):
            if os.path.exists(summary_path(work, t, seed)):
                archive_from(work, archive, t, seed)
    got = {t: {} for t in PIPELINES}
    for t, name in PIPELINES.items():
        study = set(seeds(archive, t))
        for f in glob.glob(os.path.join(archive, name, "seed*.json")):
            seed = int(os.path.basename(f)[4:-5])
            if seed in failed(archive, t):
                raise ValueError(f"{f}: seed {seed} is archived but also recorded as failed")
            if seed in study:
                got[t][seed] = checked(f)
    return got


def status(archive, got):
    """The counts, and no metric."""
    lines = [f"{t} thick ({PIPELINES[t]}): {len(got[t])} of {N} samples archived, {len(failed(archive, t))} failed"
             for t in sorted(got)]
    missing = [f"{t}:{s}" for t, s in order(archive) if s not in got[t]]
    lines.append("complete: the verdict may be looked at" if not missing else f"next: {missing[0]} ({len(missing)} to run)")
    return "\n".join(lines)


def verdict(archive, got):
    """The single look: each metric of 30 thick against 70 at N_d - N_d0 = 168."""
    if any(len(got[t]) < N for t in got):
        raise SystemExit("verdict refused: the study is fixed as one look at all its samples\n" + status(archive, got))
    a = [got[30][s] for s in seeds(archive, 30)]
    b = [got[REFERENCE][s] for s in seeds(archive, REFERENCE)]
    # the seeds that failed and were replaced (§6i's rule), said with the verdict
    replaced = "; ".join(f"{t} thick: {sorted(failed(archive, t)) or 'none'}" for t in sorted(got))
    out = [f"30 thick against {REFERENCE} thick at N_d - N_d0 = {ABRADED}, {len(a)} against {len(b)} samples "
           f"((30 − {REFERENCE}) / {REFERENCE}, {LEVEL:.0%} intervals, one look):",
           f"seeds failed and replaced by the next: {replaced}", "",
           "| metric | difference | 90 % interval | within 10 % | samples with a value (30 / 70) |",
           "|---|---|---|---|---|"]
    passed = 0
    for key, label, per_area in ds.METRICS:
        if key not in ab.FIGURE_METRICS:
            continue
        va, vb = ab.values(a, key, per_area, SIDE), ab.values(b, key, per_area, SIDE)
        # a metric without a value (a decay with no fit) leaves its sample out: counted here
        na, nb = int(np.isfinite(va).sum()), int(np.isfinite(vb).sum())
        got_diff = ab.difference(va, vb, LEVEL)
        if got_diff is None:
            out.append(f"| {label} | – | – | no (too few values) | {na} / {nb} |")
            continue
        rel, lo, hi = got_diff
        ok = ab.within_10(lo, hi)
        passed += ok == "yes"
        out.append(f"| {label} | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {ok} | {na} / {nb} |")
    out += ["", f"{passed} of {len(ab.FIGURE_METRICS)} metrics within 10 %"]
    return "\n".join(out)


# a stage's closing line: "NAME: STEPS steps ...", "RATE particle-steps/s" and, resumed,
# "(this run's K steps)", the steps the rate is over
STAGE_LINE = re.compile(r"^(sinter|compact|abrade): (\d+) steps\b")
RATE = re.compile(r"(\d[\d.]*(?:e[+-]?\d+)?) particle-steps/s(?: \(this run's (\d+) steps\))?")
STAGES = ("sinter", "compact", "abrade")


def timings(work, got):
    """Each archived sample's stage step counts and rates from its run.log, and nothing else
    of those lines (they hold metrics). The abrasion's step count is left out too: the steps
    to 168 abraded measure how fast the sample was damaged."""
    out = ["| sample | sinter steps | sinter particle-steps/s | compact steps | compact particle-steps/s | "
           "abrade particle-steps/s |", "|---|---|---|---|---|---|"]
    for t in sorted(got):
        for seed in sorted(got[t]):
            log = log_path(work, t, seed)
            cells = {k: ("–", "–") for k in STAGES}
            if os.path.exists(log):
                for line in open(log):
                    m = STAGE_LINE.match(line)
                    r = RATE.search(line)
                    if m:
                        rate = (r.group(1) + (f" (this run's {r.group(2)} steps)" if r.group(2) else "")) if r else "–"
                        cells[m.group(1)] = (m.group(2), rate)
            row = [*cells["sinter"], *cells["compact"], cells["abrade"][1]]
            out.append(f"| {t}:{seed} | " + " | ".join(row) + " |")
    return "\n".join(out)


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def start(ssdem, digest, work, t, seed):
    """Starts one sample through its pipeline on one thread, its output appended to its log;
    returns the process, the log and where this run's output begins in it."""
    log = log_path(work, t, seed)
    os.makedirs(os.path.dirname(log), exist_ok=True)
    offset = os.path.getsize(log) if os.path.exists(log) else 0
    with open(os.path.join(os.path.dirname(log), "study_binary.txt"), "a") as fh:
        fh.write(digest + "\n")
    pipeline = os.path.join(ROOT, "pipelines", f"{PIPELINES[t]}.json")
    cmd = [ssdem, "run", pipeline, "--seed", str(seed), "--threads", "1", "--quiet",
           "--workdir", os.path.join(work, PIPELINES[t])]
    out = open(log, "a")
    # its own process group: a Ctrl-C reaches the children through this script only
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    return proc, out, offset


def study_binary(ssdem, work):
    """A copy of `ssdem` in the work directory, which the samples run: a rebuild of the
    original does not change the binary under a running study. Returns it and its SHA-256."""
    copy = os.path.join(work, "fresh_study_ssdem")
    fd, tmp = tempfile.mkstemp(dir=work, prefix="fresh_study_ssdem.", suffix=".tmp")
    with os.fdopen(fd, "wb") as fh, open(ssdem, "rb") as src:
        shutil.copyfileobj(src, fh)
    os.chmod(tmp, 0o755)
    os.replace(tmp, copy)  # a child still running the old copy keeps its file
    return copy, sha256(copy)


def run(work, archive, ssdem, jobs, limit):
    """Runs the samples not yet archived, `jobs` at a time, archiving each as it ends; at most
    `limit` new samples (None: all), retries aside."""
    os.makedirs(work, exist_ok=True)
    lock = open(os.path.join(work, "fresh_study.lock"), "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise SystemExit(f"{lock.name}: another fresh_study.py run holds the study")
    stop = []
    running = {}  # (t, seed) -> (process, log, offset)

    def on_signal(sig, _frame):
        # the first signal interrupts the samples, which write their checkpoints; a second
        # one sent on to ssdem would end it without one
        if not stop:
            for proc, _, _ in running.values():
                proc.send_signal(signal.SIGINT)
        stop.append(sig)

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    ssdem, digest = study_binary(ssdem, work)
    got = collect(work, archive)
    queue = collections.deque((t, s) for t, s in order(archive) if s not in got[t])
    retry = collections.deque()  # samples that failed once, resumed next, whatever the limit
    started = 0
    ended = set()  # the samples this run has seen end, archived or not
    error = None

    def replace(t):
        # the seed that takes a failed one's place: the one of its thickness nothing has run
        queue.extend((t2, s2) for t2, s2 in order(archive) if t2 == t and s2 not in got[t]
                     and (t2, s2) not in ended and (t2, s2) not in running and (t2, s2) not in queue)

    def fresh():
        return queue and (limit is None or started < limit)

    while running or (not stop and (retry or fresh())):
        while not stop and len(running) < jobs and (retry or fresh()):
            if retry:
                t, s = retry.popleft()
            else:
                t, s = queue.popleft()
                started += 1
            running[(t, s)] = start(ssdem, digest, work, t, s)
            if stop:  # a signal between the start and the line above
                running[(t, s)][0].send_signal(signal.SIGINT)
        time.sleep(0.2)
        for (t, s), (proc, out, offset) in list(running.items()):
            rc = proc.poll()
            if rc is None:
                continue
            out.close()
            del running[(t, s)]
            ended.add((t, s))
            log = log_path(work, t, s)
            with open(log) as fh:
                fh.seek(offset)
                said = fh.read()
            try:
                if rc == 0:
                    try:
                        archive_from(work, archive, t, s)
                        got[t][s] = True
                        print(f"{t}:{s} archived", flush=True)
                    except Refused as e:
                        write_json(failed_path(archive, t, s), {"refused": str(e), "log": log, BINARY: digest}, once=True)
                        print(f"{t}:{s} ended without the state the study compares ({e}): recorded as failed, "
                              "replaced by the next seed", flush=True)
                        replace(t)
                elif stop or INTERRUPTED in said:
                    print(f"{t}:{s} interrupted (exit status {rc}; its checkpoint continues it; {log})", flush=True)
                elif BUSY in said:
                    print(f"{t}:{s} busy: another ssdem is writing its output, not counted as a failure ({log})",
                          flush=True)
                else:
                    tries = tries_path(archive, t, s)
                    n = (json.load(open(tries))["failures"] if os.path.exists(tries) else 0) + 1
                    write_json(tries, {"failures": n, "exit_status": rc, "log": log, BINARY: digest})
                    if n < 2:
                        print(f"{t}:{s} failed (exit status {rc}; {log}); trying once more from its checkpoint",
                              flush=True)
                        retry.append((t, s))
                    else:
                        write_json(failed_path(archive, t, s), {"exit_status": rc, "log": log, BINARY: digest},
                                   once=True)
                        print(f"{t}:{s} failed twice (exit status {rc}; {log}): recorded as failed, replaced by the "
                              "next seed", flush=True)
                        replace(t)
            except (Differs, ValueError) as e:
                # a sample that did not reproduce, or no seed left: the study stops as a whole
                error = error or str(e)
                print(f"{t}:{s}: {e}; stopping the study", flush=True)
                on_signal(signal.SIGTERM, None)
    print(status(archive, collect(work, archive)))
    if error:
        raise SystemExit(f"fresh_study.py: {error}")
    if stop:
        sys.exit(1)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["run", "status", "timings", "verdict"])
    ap.add_argument("--work", default=os.path.join(ROOT, "work"))
    ap.add_argument("--archive", default=os.path.join(ROOT, "data", "accuracy", "fresh_summaries"))
    ap.add_argument("--ssdem", default=os.path.join(ROOT, "target", "release", "ssdem"))
    ap.add_argument("--jobs", type=int, default=1, help="samples run at once, one thread each")
    ap.add_argument("--max", type=int, default=None, help="start at most this many new samples (retries aside)")
    a = ap.parse_args()
    if a.jobs < 1:
        ap.error(f"--jobs: expected at least 1, got {a.jobs}")
    if a.max is not None and a.max < 0:
        ap.error(f"--max: expected at least 0, got {a.max}")
    work, archive, ssdem = (os.path.abspath(p) for p in (a.work, a.archive, a.ssdem))
    try:
        if a.command == "run":
            if not os.access(ssdem, os.X_OK):
                ap.error(f"--ssdem: {ssdem} is not an executable")
            run(work, archive, ssdem, a.jobs, a.max)
        elif a.command == "status":
            print(status(archive, collect(work, archive)))
        elif a.command == "timings":
            print(timings(work, collect(work, archive)))
        else:
            print(verdict(archive, collect(work, archive)))
    except ValueError as e:
        raise SystemExit(f"fresh_study.py: {e}")


if __name__ == "__main__":
    main()
