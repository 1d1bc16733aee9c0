//! Bad snapshots get a clear one-line error naming the file and the dataset, never a panic,
//! and no output: truncated files, missing datasets, wrong shapes, NaN in the state, an
//! unknown format version; stage-order violations.

mod common;
use common::cli::*;
use std::path::Path;

fn damaged(dir: &Path, src: &Path, name: &str, damage: impl FnOnce(&hdf5::File)) -> String {
    let p = dir.join(name);
    std::fs::copy(src, &p).unwrap();
    let _no_spawn = files();
    let f = hdf5::File::open_rw(&p).unwrap();
    damage(&f);
    drop(f);
    p.display().to_string()
}

/// A copy of `src` named `name` in which row `k` of the 1-D `dataset` is `x`.
fn one_value<T: hdf5::H5Type + Copy>(dir: &Path, src: &Path, name: &str, dataset: &str, k: usize, x: T) -> String {
    damaged(dir, src, name, |f| {
        let ds = f.dataset(dataset).unwrap();
        let mut v = ds.read_1d::<T>().unwrap();
        v[k] = x;
        ds.write(&v).unwrap();
    })
}

/// A copy of `src` named `name` in which cell `at` (row, column) of the 2-D `dataset` is `x`.
fn one_cell(dir: &Path, src: &Path, name: &str, dataset: &str, at: [usize; 2], x: f64) -> String {
    damaged(dir, src, name, |f| {
        let ds = f.dataset(dataset).unwrap();
        let mut v = ds.read_2d::<f64>().unwrap();
        v[at] = x;
        ds.write(&v).unwrap();
    })
}

#[test]
fn damaged_snapshots_are_refused_with_the_dataset_named() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let out = at(d, "out.h5");
    let refuse = |input: &str, want: &str| {
        let e = ssdem_fails(&["abrade", input, "-o", &out, "--steps", "5", "--quiet"]);
        assert!(e.contains(want) && e.contains(input), "expected {want:?} naming {input}, got: {e}");
        assert!(!e.contains("panicked"), "{e}");
        assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
        assert!(!Path::new(&out).exists());
    };
    // truncated
    let t = d.join("truncated.h5");
    let bytes = std::fs::read(&c).unwrap();
    std::fs::write(&t, &bytes[..bytes.len() / 2]).unwrap();
    refuse(&t.display().to_string(), "not a readable HDF5 file");
    // missing dataset
    let m = damaged(d, &c, "missing.h5", |f| f.unlink("ssdem/state/velocity").unwrap());
    refuse(&m, "missing dataset /ssdem/state/velocity");
    // wrong shape
    let w = damaged(d, &c, "shape.h5", |f| {
        f.unlink("ssdem/state/torque").unwrap();
        let g = f.group("ssdem/state").unwrap();
        g.new_dataset_builder()
            .with_data(&ndarray::Array2::<f64>::zeros((3, 2)))
            .create("torque")
            .unwrap();
    });
    refuse(&w, "dataset /ssdem/state/torque: expected shape");
    // a type HDF5 would convert with a loss: f32 positions (no longer the f64 state that
    // continues to the bit), signed joint pairs (negatives clipped), float status codes
    let retyped = |name: &str, group: &str, ds: &str, with: &dyn Fn(&hdf5::Group)| {
        damaged(d, &c, name, |f| {
            let g = f.group(group).unwrap();
            g.unlink(ds).unwrap();
            with(&g);
        })
    };
    let n_spheres = ssdem::io::read(&c).unwrap().sys.particles.len();
    let f32_pos = retyped("f32.h5", "ssdem/state", "position", &|g| {
        let v = ndarray::Array2::<f32>::from_elem((n_spheres, 3), 0.5);
        g.new_dataset_builder().with_data(&v).create("position").unwrap();
    });
    refuse(&f32_pos, "dataset /ssdem/state/position: expected float64 values, found float32");
    let signed = retyped("signed.h5", "ssdem/joints", "pairs", &|g| {
        let n = ssdem::io::read(&c).unwrap().sys.joints.len();
        let v = ndarray::Array2::<i64>::from_elem((n, 2), 1);
        g.new_dataset_builder().with_data(&v).create("pairs").unwrap();
    });
    refuse(&signed, "dataset /ssdem/joints/pairs: expected uint64 values, found int64");
    let float_status = retyped("fstatus.h5", "ssdem/state", "status", &|g| {
        let v = ndarray::Array1::<f64>::zeros(n_spheres);
        g.new_dataset_builder().with_data(&v).create("status").unwrap();
    });
    refuse(&float_status, "dataset /ssdem/state/status: expected uint8 values, found float64");
    // trajectory frames out of order (analyze finds a frame by its step), and a frame's
    // status code out of range
    let framed = at(d, "framed.h5");
    ssdem(&[
        "abrade",
        &c.display().to_string(),
        "-o",
        &framed,
        "--steps",
        "20",
        "--frame-every",
        "10",
        "--set",
        "output.milestones_time=[1.0]",
        "--quiet",
    ]);
    let framed = Path::new(&framed);
    let swapped = damaged(d, framed, "swapped.h5", |f| {
        let ds = f.dataset("particles/all/position/step").unwrap();
        let mut v = ds.read_1d::<i64>().unwrap();
        assert!(v.len() >= 2, "two frames at least: {v:?}");
        v.swap(0, 1);
        ds.write(&v).unwrap();
    });
    refuse(
        &swapped,
        "dataset /particles/all/position/step: expected steps that rise from frame to frame, found",
    );
    // a history after the state (a frame later than the state's step) and a series that
    // goes back: analyze would measure a negative lag, or miss the first row of a mark
    let state_step = ssdem::io::read(framed).unwrap().sys.step;
    let future = damaged(d, framed, "future.h5", |f| {
        let ds = f.dataset("particles/all/position/step").unwrap();
        let mut v = ds.read_1d::<i64>().unwrap();
        *v.last_mut().unwrap() = state_step + 10;
        ds.write(&v).unwrap();
    });
    refuse(
        &future,
        &format!(
            "dataset /particles/all/position/step: expected steps at or before the state's (step {state_step}), found {}",
            state_step + 10
        ),
    );
    let back = damaged(d, framed, "back.h5", |f| {
        let ds = f.dataset("ssdem/series/step").unwrap();
        let mut v = ds.read_1d::<i64>().unwrap();
        assert!(v.len() >= 2, "two series rows at least: {v:?}");
        v[1] = v[0] - 1;
        ds.write(&v).unwrap();
    });
    refuse(&back, "dataset /ssdem/series/step: expected steps that do not go back, found");
    let frame_status = damaged(d, framed, "framestatus.h5", |f| {
        let ds = f.dataset("particles/all/status/value").unwrap();
        let mut v = ds.read_2d::<u8>().unwrap();
        v[[0, 2]] = 7;
        ds.write(&v).unwrap();
    });
    refuse(&frame_status, "frame 0: particle 2: expected a status 0, 1 or 2, found 7");
    // a milestone's status code out of range, and an analysis whose profiles disagree in length
    let milestone = damaged(d, framed, "milestone.h5", |f| {
        let ds = f.dataset("ssdem/milestones/status").unwrap();
        let mut v = ds.read_2d::<u8>().unwrap();
        v[[0, 2]] = 9;
        ds.write(&v).unwrap();
    });
    refuse(
        &milestone,
        "/ssdem/milestones/status: row 0: particle 2: expected a status 0, 1 or 2, found 9",
    );
    let analysed = at(d, "analysed.h5");
    ssdem(&["analyze", &framed.display().to_string(), "-o", &analysed, "--quiet"]);
    let short = damaged(d, Path::new(&analysed), "short.h5", |f| {
        let g = f.group("ssdem/analysis").unwrap();
        let n = g.dataset("h").unwrap().size();
        g.unlink("crack_density").unwrap();
        g.new_dataset_builder()
            .with_data(&ndarray::Array1::<f64>::zeros(n - 1))
            .create("crack_density")
            .unwrap();
    });
    let e = ssdem_fails(&["inspect", &short]);
    assert!(e.contains("dataset /ssdem/analysis/crack_density: expected shape"), "{e}");
    // NaN in the state
    let n = one_cell(d, &c, "nan.h5", "ssdem/state/velocity", [3, 1], f64::NAN);
    refuse(&n, "non-finite value at particle 3");
    // a box without height (FORMAT.md: the edges hold lx, ly and the z extent)
    let flat = one_cell(d, &c, "flat.h5", "particles/all/box/edges/value", [0, 2], -5.0);
    refuse(
        &flat,
        "dataset /particles/all/box/edges/value: expected lx, ly and the z extent finite and > 0 in every frame, found [",
    );
    // codes and values out of range, each named with its dataset and row
    let orientation = one_cell(d, &c, "orientation.h5", "ssdem/state/orientation", [2, 0], 2.0);
    refuse(
        &orientation,
        "dataset /ssdem/state/orientation: particle 2: expected a finite unit quaternion",
    );
    let species = one_value(d, &c, "species.h5", "particles/all/species", 4, 256i32);
    refuse(
        &species,
        "dataset /particles/all/species: particle 4: expected a code 0, 1 or 2, found 256",
    );
    let grain = one_value(d, &c, "grain.h5", "ssdem/state/grain", 4, 7i64);
    refuse(
        &grain,
        "dataset /ssdem/state/grain: particle 4, a sphere of species 0 or 2: expected −1 (no grain), found 7",
    );
    let loose = damaged(d, &c, "loose_grain.h5", |f| {
        let ds = f.dataset("ssdem/state/grain").unwrap();
        let mut v = ds.read_1d::<i64>().unwrap();
        let last = v.len() - 1;
        assert!(v[last] >= 0, "the compaction inserts the grains last");
        v[last] = -1;
        ds.write(&v).unwrap();
    });
    refuse(&loose, "an abrasive sphere (species 1): expected a grain id ≥ 0, found -1");
    let kind = one_value(d, &c, "kind.h5", "ssdem/joints/kind", 1, 7u8);
    refuse(
        &kind,
        "dataset /ssdem/joints/kind: row 1: expected 0 (silica) or 1 (abrasive), found 7",
    );
    let rest = one_value(d, &c, "rest.h5", "ssdem/joints/rest_length", 0, -5.0f64);
    refuse(&rest, "dataset /ssdem/joints/rest_length: row 0: expected a finite length > 0");
    let broken_step = one_value(d, &c, "broken_step.h5", "ssdem/joints/broken_step", 0, 1_000_000_000_000i64);
    refuse(
        &broken_step,
        "dataset /ssdem/joints/broken_step: row 0: expected −1 for an intact joint and a step in [0, ",
    );
    let start = damaged(d, &c, "abrade_start.h5", |f| {
        let g = f.group("ssdem/state").unwrap();
        g.attr("abrade_start_step").unwrap().write_scalar(&1_000_000_000_000i64).unwrap();
    });
    refuse(&start, "attribute abrade_start_step: expected −1 (not abraded) or a step in [0, ");
    let mass = damaged(d, &c, "wall_mass.h5", |f| {
        let g = f.group("ssdem/walls").unwrap();
        g.attr("upper_mass").unwrap().write_scalar(&-1.0f64).unwrap();
    });
    refuse(&mass, "attribute upper_mass: expected a finite mass ≥ 0, found -1");
    // a time that is not a time, a sphere outside the periodic box, a pair bonded twice
    let time = damaged(d, &c, "time.h5", |f| {
        let g = f.group("ssdem/state").unwrap();
        g.attr("time").unwrap().write_scalar(&f64::NAN).unwrap();
    });
    refuse(&time, "/ssdem/state: attribute time: expected a finite time ≥ 0, found NaN");
    let outside = one_cell(d, &c, "outside.h5", "ssdem/state/position", [5, 0], 1e12);
    refuse(
        &outside,
        "dataset /ssdem/state/position: particle 5: expected x in [0, 12] and y in [0, 12] (wrapped into the box)",
    );
    let twice = damaged(d, &c, "twice.h5", |f| {
        let ds = f.dataset("ssdem/joints/pairs").unwrap();
        let mut v = ds.read_2d::<u64>().unwrap();
        let first = v.row(0).to_owned();
        v.row_mut(3).assign(&first);
        ds.write(&v).unwrap();
    });
    refuse(&twice, "dataset /ssdem/joints/pairs: rows 0 and 3 both join particles");
    // a box that is not the scene's (every wrap divides by it)
    let edge = |name: &str, lx: f64| {
        damaged(d, &c, name, |f| {
            let ds = f.dataset("particles/all/box/edges/value").unwrap();
            let mut v = ds.read_2d::<f64>().unwrap();
            let last = v.nrows() - 1;
            v[[last, 0]] = lx;
            ds.write(&v).unwrap();
        })
    };
    refuse(
        &edge("edges.h5", 13.0),
        "dataset /particles/all/box/edges/value: expected the last frame's box to be /ssdem/config's domain.lx × domain.ly = 12 × 12, found 13 × 12",
    );
    refuse(
        &edge("edges0.h5", 0.0),
        "dataset /particles/all/box/edges/value: expected lx, ly and the z extent finite and > 0 in every frame, found [0.0, 12.0, ",
    );
    // unknown format version
    let v = damaged(d, &c, "version.h5", |f| {
        let g = f.group("ssdem").unwrap();
        g.delete_attr("format_version").unwrap();
        g.new_attr::<i64>().create("format_version").unwrap().write_scalar(&99i64).unwrap();
    });
    refuse(&v, "format_version 99 is not supported");
    // a byte of the stored scene flipped to invalid UTF-8 (the HDF5 library does not check)
    let u = d.join("utf8.h5");
    let mut bytes = std::fs::read(&c).unwrap();
    let at_key = bytes
        .windows(9)
        .position(|w| w == b"\"contact\"")
        .expect("the scene text is stored verbatim");
    bytes[at_key + 1] = 0x80;
    std::fs::write(&u, &bytes).unwrap();
    refuse(&u.display().to_string(), "dataset /ssdem/config: expected UTF-8 text");
    // not an ssdem file at all
    let o = d.join("other.h5");
    {
        let _no_spawn = files();
        hdf5::File::create(&o).unwrap().create_group("data").unwrap();
    }
    refuse(&o.display().to_string(), "not an ssdem snapshot");
}

#[test]
fn stage_order_violations_are_refused() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    // (a compact output is continued: tests/determinism.rs)
    assert!(c.exists());
    let e = ssdem_fails(&["compact", &at(d, "g.h5"), "-o", &at(d, "cc.h5"), "--quiet"]);
    assert!(
        e.contains("compact needs the output of sinter or compact") && e.contains("this file is the output of generate"),
        "{e}"
    );
    // FORMAT.md's continuation of a sinter output: a sintering runs to its own end, so no
    // step is taken and the output holds the input's state, with a warning
    let e = ssdem(&["sinter", &at(d, "s.h5"), "-o", &at(d, "ss.h5"), "--quiet"]);
    assert!(
        e.contains("bonded already") && e.contains("no step was taken") && e.contains("--resume"),
        "{e}"
    );
    assert_same_state(&d.join("s.h5"), &d.join("ss.h5"));
    let ss = ssdem::io::read(&d.join("ss.h5")).expect("read ss.h5");
    assert_eq!(ss.provenance.stage, "sinter");
    assert_eq!(ss.provenance.parent, at(d, "s.h5"), "its parent");
    // its joints are made: a --set of a sintering key would describe a sintering that never ran
    let e = ssdem_fails(&[
        "sinter",
        &at(d, "s.h5"),
        "-o",
        &at(d, "sd.h5"),
        "--set",
        "sinter.drag=0.9",
        "--quiet",
    ]);
    assert!(e.contains("sinter.drag") && e.lines().count() == 1, "{e}");
    assert!(!d.join("sd.h5").exists());
    let e = ssdem_fails(&["sinter", &c.display().to_string(), "-o", &at(d, "sc.h5"), "--quiet"]);
    assert!(e.contains("sinter needs the output of generate or sinter"), "{e}");
    let e = ssdem_fails(&["abrade", &at(d, "g.h5"), "-o", &at(d, "a.h5"), "--quiet"]);
    assert!(e.contains("abrade needs the output of compact or abrade"), "{e}");
    // a compaction cut short, its wall still moving onto the grains: the abrasion would
    // begin with the body falling, so abrade refuses it unless --unrested (--force, which
    // `run` gives every stage, only overwrites)
    let m = ssdem(&[
        "compact",
        &at(d, "s.h5"),
        "-o",
        &at(d, "c100.h5"),
        "--set",
        "compact.max_steps=100",
        "--quiet",
    ]);
    assert!(m.contains("NOT at rest"), "{m}");
    let e = ssdem_fails(&["abrade", &at(d, "c100.h5"), "-o", &at(d, "a100.h5"), "--steps", "10", "--quiet"]);
    assert!(
        e.contains("c100.h5: a compact output NOT at rest (0 of 3 quiet rest checks")
            && e.contains("falling onto the grains")
            && e.contains("--unrested")
            && e.lines().count() == 1,
        "{e}"
    );
    assert!(!d.join("a100.h5").exists());
    let a100 = ["abrade", &at(d, "c100.h5"), "-o", &at(d, "a100.h5"), "--steps", "10", "--quiet"];
    let e = ssdem_fails(&[&a100[..], &["--force"]].concat());
    assert!(e.contains("NOT at rest"), "{e}");
    let m = ssdem(&[&a100[..], &["--unrested"]].concat());
    assert!(m.contains("abrade: "), "{m}");
    // a file that does not record compact's rest test is judged by its state: the one at
    // rest abrades, the one cut short is refused
    let unrecorded = |src: &Path, name: &str| {
        damaged(d, src, name, |f| {
            f.group("ssdem/state").unwrap().delete_attr("compact_calm").unwrap();
        })
    };
    let e = ssdem_fails(&[
        "abrade",
        &unrecorded(&d.join("c100.h5"), "c100u.h5"),
        "-o",
        &at(d, "a100u.h5"),
        "--steps",
        "10",
        "--quiet",
    ]);
    assert!(e.contains("NOT at rest (no rest test recorded; ke/N"), "{e}");
    ssdem(&[
        "abrade",
        &unrecorded(&c, "cu.h5"),
        "-o",
        &at(d, "au.h5"),
        "--steps",
        "10",
        "--quiet",
    ]);
    // continued to rest, it abrades
    let more = "compact.max_steps=400000";
    let m = ssdem(&["compact", &at(d, "c100.h5"), "-o", &at(d, "c100r.h5"), "--set", more, "--quiet"]);
    assert!(m.contains(", at rest"), "{m}");
    ssdem(&["abrade", &at(d, "c100r.h5"), "-o", &at(d, "a100r.h5"), "--steps", "10", "--quiet"]);
    // a target the input had reached already: no step, and said so
    ssdem(&[
        "abrade",
        &c.display().to_string(),
        "-o",
        &at(d, "a1.h5"),
        "--steps",
        "30",
        "--quiet",
    ]);
    let said = ssdem(&["abrade", &at(d, "a1.h5"), "-o", &at(d, "a2.h5"), "--until-time", "1", "--quiet"]);
    assert!(said.contains("had reached abrasion time 1 already: no step was taken"), "{said}");
    assert_eq!(
        ssdem::io::read(&d.join("a2.h5")).unwrap().sys.step,
        ssdem::io::read(&d.join("a1.h5")).unwrap().sys.step
    );
    // an analyze output holds its input's state: the stages take it as they take the input,
    // and refuse it as they refuse the input
    let said = ssdem(&["analyze", &at(d, "s.h5"), "-o", &at(d, "s_an.h5"), "--quiet"]);
    assert!(said.contains("warning: analyze:") && said.contains("before any abrasion"), "{said}");
    // a generate output has nothing bonded to analyse
    let e = ssdem_fails(&["analyze", &at(d, "g.h5"), "-o", &at(d, "g_an.h5"), "--quiet"]);
    assert!(
        e.contains("analyze needs a bonded body, the output of sinter, compact or abrade (this file is the output of generate"),
        "{e}"
    );
    let e = ssdem_fails(&["abrade", &at(d, "s_an.h5"), "-o", &at(d, "a.h5"), "--quiet"]);
    assert!(
        e.contains("abrade needs the output of compact or abrade (this file is an analyze output that holds the state of a sinter output)"),
        "{e}"
    );
    // as the sinter output it holds: no step, that state
    let e = ssdem(&["sinter", &at(d, "s_an.h5"), "-o", &at(d, "ss_an.h5"), "--quiet"]);
    assert!(e.contains("bonded already") && e.contains("no step was taken"), "{e}");
    assert_same_state(&d.join("s.h5"), &d.join("ss_an.h5"));
    ssdem(&["compact", &at(d, "s_an.h5"), "-o", &at(d, "c_an.h5"), "--quiet"]);
    assert_same_state(&d.join("c_an.h5"), &c);
    let info = ssdem(&["inspect", &at(d, "s_an.h5")]);
    assert!(
        info.contains("stage        analyze") && info.contains("holds the state of a sinter output"),
        "{info}"
    );
    // its results, in one line, the summary's metrics named
    assert!(
        info.contains("at the final state: abrasion time") && info.contains("SSD thickness") && info.contains("ML decay length"),
        "{info}"
    );
}

#[test]
fn a_numerical_blow_up_stops_with_the_cause_and_a_diagnostic_snapshot() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    // without --force the step is refused before running, with the limit and the way out
    let e = ssdem_fails(&[
        "abrade",
        &c.display().to_string(),
        "-o",
        &at(d, "a.h5"),
        "--set",
        "integration.dt=1.2",
    ]);
    assert!(e.contains("exceeds the stability limit") && e.contains("--force"), "{e}");
    assert_eq!(e.lines().filter(|l| l.starts_with("ssdem: error")).count(), 1, "{e}");
    assert!(!d.join("a.h5").exists());
    // with it, the run blows up and says so
    let forced = |steps: &str| {
        let c = c.display().to_string();
        let args = [
            "abrade",
            &c,
            "-o",
            &at(d, "a.h5"),
            "--steps",
            steps,
            "--set",
            "integration.dt=1.2",
            "--force",
            "--quiet",
        ];
        ssdem_fails(&args)
    };
    let e = forced("3000");
    assert!(
        e.contains("numerical blow-up") && e.contains("critical time step") && e.contains("a.blowup.h5"),
        "{e}"
    );
    assert!(!d.join("a.h5").exists() && d.join("a.blowup.h5").exists());
    let snap = ssdem::io::read(&d.join("a.blowup.h5")).unwrap();
    let start = ssdem::io::read(&c).unwrap().sys.step;
    assert!(
        snap.sys.step - start <= 100,
        "detected within 100 steps, at {}",
        snap.sys.step - start
    );
    // a run that ends between two periodic checks (here after 10 steps, blown up by then)
    // is checked at its end too: no snapshot of the blown-up state under the output's name
    std::fs::remove_file(d.join("a.blowup.h5")).unwrap();
    let e = forced("10");
    assert!(e.contains("numerical blow-up"), "{e}");
    assert!(!d.join("a.h5").exists() && d.join("a.blowup.h5").exists());
    assert_eq!(ssdem::io::read(&d.join("a.blowup.h5")).unwrap().sys.step, start + 10);
}

/// `analyze --json` obeys the output rules: an existing summary is kept without `--force`,
/// a summary in a missing directory is refused before anything is written.
#[test]
fn the_summary_json_is_an_output_like_the_snapshot() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let (out, json) = (at(d, "an.h5"), at(d, "an.json"));
    std::fs::write(&json, "{\"kept\": true}").unwrap();
    let e = ssdem_fails(&["analyze", &c, "-o", &out, "--json", &json]);
    assert!(e.contains("an.json: exists; pass --force"), "{e}");
    assert!(!Path::new(&out).exists());
    assert_eq!(std::fs::read_to_string(&json).unwrap(), "{\"kept\": true}");
    let e = ssdem_fails(&["analyze", &c, "-o", &out, "--json", &at(d, "no/such/an.json")]);
    assert!(e.contains("does not exist"), "{e}");
    assert!(!Path::new(&out).exists());
    ssdem(&["analyze", &c, "-o", &out, "--json", &json, "--force"]);
    assert!(std::fs::read_to_string(&json).unwrap().contains("n_broken"));
}

/// `--mcap` never takes the place of the stage's input, output, checkpoint or the output's
/// lock, however the path is spelled, and with `--force` too, nor has a lock that would be
/// one of them; the files stay as they were.
#[test]
fn an_mcap_stream_never_replaces_the_input_the_output_or_the_checkpoint() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let input = at(d, "in.h5");
    std::fs::copy(&c, &input).unwrap();
    let before = ssdem::io::atomic::sha256_file(Path::new(&input)).unwrap();
    let out = at(d, "out.h5");
    let abrade = |mcap: &str| {
        let args = ["abrade", &input, "-o", &out, "--mcap", mcap, "--steps", "300", "--force", "--quiet"];
        ssdem_fails(&args)
    };
    for (mcap, what) in [
        (out.clone(), "the output -o"),
        (format!("{}/./out.h5", d.display()), "the output -o"),
        (input.clone(), "the input"),
        (format!("{}/./in.h5", d.display()), "the input"),
        (at(d, "out.ckpt.h5"), "the output's checkpoint"),
        (at(d, "out.h5.lock"), "the output's lock"),
        (at(d, "out.ckpt.h5.lock"), "the checkpoint's lock"),
    ] {
        let e = abrade(&mcap);
        assert!(e.contains(&format!("--mcap names {what}")) && e.contains(&mcap), "{mcap}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(!Path::new(&out).exists(), "{mcap}: no output");
        assert_eq!(
            ssdem::io::atomic::sha256_file(Path::new(&input)).unwrap(),
            before,
            "{mcap}: input kept"
        );
    }
    // the stream's own lock (PATH.lock) would be the output, or the input
    let (lock_named_out, lock_named_in) = (at(d, "out.lock"), at(d, "in.lock"));
    let (mcap_out, mcap_in) = (at(d, "out"), at(d, "in"));
    std::fs::copy(&c, &lock_named_in).unwrap();
    for (args, mcap, what) in [
        (
            ["abrade", &input, "-o", &lock_named_out, "--mcap", &mcap_out],
            &mcap_out,
            "the output -o",
        ),
        (["abrade", &lock_named_in, "-o", &out, "--mcap", &mcap_in], &mcap_in, "the input"),
    ] {
        let args: Vec<&str> = args.iter().copied().chain(["--steps", "300", "--force", "--quiet"]).collect();
        let e = ssdem_fails(&args);
        assert!(e.contains(&format!("--mcap's lock {mcap}.lock would be {what}")), "{mcap}: {e}");
        assert!(
            !Path::new(&lock_named_out).exists() && !Path::new(&out).exists(),
            "{mcap}: no output"
        );
    }
    std::fs::remove_file(&lock_named_in).unwrap();
    let left = temporaries_and_locks(d);
    assert!(left.is_empty(), "{left:?}");
}

/// Exports and `analyze --json` never write over their input or the snapshot output, and no
/// stage over its `--config` file, however the path is spelled and with `--force` too.
#[test]
fn exports_and_the_summary_never_replace_the_input_or_the_snapshot() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let victim = at(d, "victim.h5");
    std::fs::copy(&c, &victim).unwrap();
    let sha = |p: &str| ssdem::io::atomic::sha256_file(Path::new(p)).unwrap();
    let before = sha(&victim);
    let dotted = format!("{}/./victim.h5", d.display());
    #[cfg(unix)]
    std::os::unix::fs::symlink(&victim, d.join("link.h5")).unwrap();
    for args in [
        vec!["export", "lammps", &victim, "-o", &victim, "--force"],
        vec!["export", "lammps", &victim, "-o", &dotted, "--force"],
        vec!["export", "mcap", &victim, "-o", &dotted, "--force"],
        vec!["export", "mcap", &dotted, "-o", &victim, "--force"],
        #[cfg(unix)]
        vec!["export", "mcap", &victim, "-o", &at(d, "link.h5"), "--force"],
    ] {
        let e = ssdem_fails(&args);
        assert!(e.contains("would replace the input"), "{args:?}: {e}");
        assert_eq!(sha(&victim), before, "{args:?}");
    }
    // XDMF goes beside the snapshot: not over a snapshot named *.xdmf
    let x = at(d, "v.xdmf");
    std::fs::copy(&c, &x).unwrap();
    let e = ssdem_fails(&["export", "xdmf", &x, "--force"]);
    assert!(e.contains("v.xdmf") && e.contains("expected a snapshot named *.h5"), "{e}");
    assert_eq!(sha(&x), before);
    // nor under a name its references cannot hold (FILE:/dataset): nothing written
    let colon = at(d, "run:1.h5");
    std::fs::copy(&c, &colon).unwrap();
    let e = ssdem_fails(&["export", "xdmf", &colon]);
    assert!(e.contains("run:1.h5") && e.contains("without ':'"), "{e}");
    let e = ssdem_fails(&["export", "xdmf", &at(d, "gone:1.h5")]);
    assert!(e.contains("gone:1.h5: no such file"), "{e}");
    assert!(!d.join("run:1.xdmf").exists());
    // the summary: not over the snapshot output, nor over the input
    let out = at(d, "out3.h5");
    let e = ssdem_fails(&["analyze", &victim, "-o", &out, "--json", &at(d, "./out3.h5")]);
    assert!(e.contains("--json names the snapshot output -o"), "{e}");
    assert!(!Path::new(&out).exists());
    let e = ssdem_fails(&["analyze", &victim, "-o", &out, "--json", &dotted, "--force"]);
    assert!(e.contains("--json names the input"), "{e}");
    assert!(!Path::new(&out).exists());
    assert_eq!(sha(&victim), before);
    // the LAMMPS import: not over its data file
    let data = at(d, "v.data");
    ssdem(&["export", "lammps", &victim, "-o", &data, "--quiet"]);
    let dsha = sha(&data);
    let e = ssdem_fails(&["import", "lammps", &data, "-o", &format!("{}/./v.data", d.display()), "--force"]);
    assert!(e.contains("would replace the input"), "{e}");
    assert_eq!(sha(&data), dsha);
    // nor any stage over its --config scene file
    let cfg = at(d, "cfg.json");
    std::fs::write(&cfg, r#"{"abrade": {"velocity": 0.02}}"#).unwrap();
    let e = ssdem_fails(&[
        "generate",
        "--config",
        &cfg,
        "-o",
        &format!("{}/./cfg.json", d.display()),
        "--force",
    ]);
    assert!(e.contains("would replace the --config file"), "{e}");
    let e = ssdem_fails(&["abrade", &victim, "-o", &cfg, "--config", &cfg, "--force", "--steps", "5"]);
    assert!(e.contains("would replace the --config file"), "{e}");
    assert_eq!(std::fs::read_to_string(&cfg).unwrap(), r#"{"abrade": {"velocity": 0.02}}"#);
    let left = temporaries_and_locks(d);
    assert!(left.is_empty(), "{left:?}");
}

/// `analyze` only reads the state: a `--set` or `--config` of a key an earlier stage used up
/// (the box, the seed of the grains) is refused, as it would write a snapshot whose document
/// does not describe its spheres, and so is one of a physics key (the velocity, the time
/// step); its own keys (`analyze.*`) apply.
#[test]
fn analyze_refuses_keys_fixed_by_earlier_stages() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let out = at(d, "anx.h5");
    let e = ssdem_fails(&["analyze", &c, "-o", &out, "--set", "domain.lx=20"]);
    assert!(
        e.contains("c.h5") && e.contains("domain.lx = 20") && e.contains("expected 12") && e.contains("generate used"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(!Path::new(&out).exists());
    let cfg = at(d, "ly.json");
    std::fs::write(&cfg, r#"{"domain": {"ly": 20}, "seed": 4}"#).unwrap();
    let e = ssdem_fails(&["analyze", &c, "-o", &out, "--config", &cfg]);
    assert!(e.contains("domain.ly = 20") && e.contains("seed = 4: expected 3"), "{e}");
    assert!(!Path::new(&out).exists());
    // a physics key no stage has used up yet would make the document (and the summary's
    // "velocity") describe a run that never happened
    let e = ssdem_fails(&[
        "analyze",
        &c,
        "-o",
        &out,
        "--set",
        "abrade.velocity=0.02",
        "--set",
        "integration.dt=0.05",
    ]);
    assert!(
        e.contains("abrade.velocity = 0.02: expected 0.01, the input's value")
            && e.contains("integration.dt = 0.05: expected 0.1")
            && e.contains("changes only its own keys (analyze.*)"),
        "{e}"
    );
    assert!(!Path::new(&out).exists());
    // the value it has, and the analysis's own keys, are fine; the output reads back
    ssdem(&["analyze", &c, "-o", &out, "--set", "domain.lx=12", "--set", "analyze.bin=1.5"]);
    let snap = ssdem::io::read(Path::new(&out)).unwrap();
    assert_eq!((snap.scene.domain.lx, snap.scene.analyze.bin), (12.0, 1.5));
}

/// `ssdem abrade … 2>&1 | head -1`, `ssdem run … | head`: a reader that closes the pipe
/// before the stage ends costs nothing. The stage saves its output and exits 0, and its
/// report lines are dropped instead of panicking (which lost the finished run).
#[test]
fn a_closed_report_pipe_never_costs_the_output() {
    use std::process::{Command, Stdio};
    let (dir, c) = tiny_chain();
    let out = dir.path().join("ab.h5");
    let mut child = {
        let _no_writer = files();
        Command::new(env!("CARGO_BIN_EXE_ssdem"))
            .args([
                "abrade",
                &c.display().to_string(),
                "-o",
                &out.display().to_string(),
                "--steps",
                "300",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    drop(child.stderr.take());
    drop(child.stdout.take());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    assert_eq!(ssdem::io::read(&out).unwrap().sys.step, ssdem::io::read(&c).unwrap().sys.step + 300);
}

/// `ssdem inspect X.h5 | head -1`: a reader that closes the pipe early ends the report
/// quietly, without a panic.
#[test]
fn inspect_ends_quietly_when_its_reader_stops() {
    use std::process::{Command, Stdio};
    let (_dir, c) = tiny_chain();
    let mut child = {
        let _no_writer = files();
        Command::new(env!("CARGO_BIN_EXE_ssdem"))
            .args(["inspect", &c.display().to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    // the read end is closed before the report is written
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "{err}");
}

/// A stop or an analysis point that can never hold is refused before any file is read:
/// `--until-time NaN` ran to the step cap, `--at-detached 0` took a frame far later.
#[test]
fn stops_and_analysis_points_that_never_hold_are_refused() {
    for (args, expected) in [
        (
            ["abrade", "in.h5", "-o", "o.h5", "--until-time", "NaN"],
            "expected a finite abrasion time of at least 0, got NaN",
        ),
        (
            ["abrade", "in.h5", "-o", "o.h5", "--until-time=-1", "--quiet"],
            "expected a finite abrasion time of at least 0, got -1",
        ),
        (
            ["analyze", "in.h5", "-o", "o.h5", "--at-time", "inf"],
            "expected a finite abrasion time of at least 0, got inf",
        ),
        (
            ["analyze", "in.h5", "-o", "o.h5", "--at-detached", "0"],
            "expected a count of at least 1",
        ),
        (
            ["analyze", "in.h5", "-o", "o.h5", "--at-abraded", "0"],
            "expected a count of at least 1",
        ),
    ] {
        let e = ssdem_fails(&args);
        assert!(e.contains(expected), "{args:?}: {e}");
        // a malformed command line: one line, clap's status 2
        assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
        let code = std::process::Command::new(env!("CARGO_BIN_EXE_ssdem"))
            .args(args)
            .output()
            .unwrap()
            .status
            .code();
        assert_eq!(code, Some(2), "{args:?}");
    }
    let e = ssdem_fails(&["analyze", "in.h5", "-o", "o.h5", "--at-detached", "3", "--at-time", "1"]);
    assert!(e.starts_with("ssdem: error: the argument") && e.trim().lines().count() == 1, "{e}");
}

#[test]
fn a_directory_a_byte_order_mark_and_a_pipeline_given_as_a_scene() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // a directory where a snapshot is expected: said so, not HDF5's own text
    let e = ssdem_fails(&["inspect", &d.display().to_string()]);
    assert!(e.contains("is a directory; expected an ssdem snapshot"), "{e}");
    // a scene file that starts with a UTF-8 byte-order mark reads as the same file without
    let bom = d.join("bom.json");
    std::fs::write(
        &bom,
        "\u{feff}{\"domain\": {\"lx\": 12, \"ly\": 12}, \"silica\": {\"thickness\": 4}}",
    )
    .unwrap();
    let b = bom.display().to_string();
    ssdem(&[
        "generate",
        "-o",
        &at(d, "g.h5"),
        "--config",
        &b,
        "--set",
        "abrasive.grains=1",
        "--quiet",
    ]);
    assert_eq!(ssdem::io::read(&d.join("g.h5")).unwrap().scene.domain.lx, 12.0);
    // a snapshot given as a scene: said so, not a UTF-8 decoding error
    let e = ssdem_fails(&["generate", "-o", &at(d, "s.h5"), "--config", &at(d, "g.h5")]);
    assert!(e.contains("g.h5: an HDF5 file (a snapshot?), not a scene"), "{e}");
    let e = ssdem_fails(&["run", &at(d, "g.h5")]);
    assert!(e.contains("g.h5: an HDF5 file (a snapshot?), not a pipeline"), "{e}");
    // a snapshot that another program holds open for writing is not called unreadable
    // (where HDF5 locks files: a file system without locks lets the reader through)
    {
        let _writer = hdf5::File::open_rw(d.join("g.h5")).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_ssdem"))
            .args(["inspect", &at(d, "g.h5")])
            .env_remove("HDF5_USE_FILE_LOCKING")
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success() || e.contains("g.h5: open for writing in another program (HDF5's file lock)"),
            "{e}"
        );
    }
    // a pipeline given as a scene: pointed to `ssdem run`
    let pipeline = concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines/quick.json");
    let e = ssdem_fails(&["generate", "-o", &at(d, "p.h5"), "--config", pipeline]);
    assert!(
        e.contains("a pipeline document (it has \"stages\"), not a scene; run it with `ssdem run"),
        "{e}"
    );
    assert!(!d.join("p.h5").exists());
    // a missing input is named before an existing output: --force would only lead to it
    std::fs::write(d.join("old.h5"), "kept").unwrap();
    for cmd in ["sinter", "analyze"] {
        let e = ssdem_fails(&[cmd, &at(d, "nope.h5"), "-o", &at(d, "old.h5")]);
        assert!(e.contains("nope.h5: no such file"), "{cmd}: {e}");
    }
    let e = ssdem_fails(&["generate", "-o", &at(d, "old.h5"), "--config", &at(d, "nope.json")]);
    assert!(e.contains("nope.json: no such file (--config)"), "{e}");
    assert_eq!(std::fs::read_to_string(d.join("old.h5")).unwrap(), "kept");
    // the measurement commands keep an existing table too, before measuring
    std::fs::write(d.join("old.csv"), "kept").unwrap();
    for cmd in ["stability", "accuracy"] {
        let e = ssdem_fails(&[cmd, "-o", &at(d, "old.csv")]);
        assert!(e.contains("old.csv: exists; pass --force"), "{cmd}: {e}");
    }
    assert_eq!(std::fs::read_to_string(d.join("old.csv")).unwrap(), "kept");
}
