//! The paper study's tooling end to end on a miniature of `pipelines/paper.json`
//! (`tests/scenes/paper-tiny.json`: two seeds, the four cases on 12 × 12 × 8): the pipeline
//! with `--jobs 2`, then `paper_collect.py`, `paper_figures.py` and `paper_verdicts.py`, whose
//! report must hold a verdict for each of the seven findings (and the three supplementary
//! ones) and the four figures.

mod common;
use common::cli::*;

#[test]
fn the_paper_scripts_run_on_a_miniature_study() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let work = at(d, "work");
    let pipeline = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/paper-tiny.json");
    ssdem(&["run", pipeline, "--workdir", &work, "--jobs", "2", "--quiet"]);
    let data = at(d, "data");
    let figs = at(d, "figures");
    let collected = script(
        "paper_collect.py",
        &[&work, "--out", &data, "--at-detached", "6", "--at-time", "300"],
    );
    assert_eq!(collected.matches("seed").count(), 8, "{collected}");
    let run: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("data/LayerOfLittle/seed2.json")).unwrap()).unwrap();
    assert_eq!(run["at_detached"]["n_detached"], 6, "the state at N_d = 6 is analysed");
    assert_eq!(run["at_detached"]["at"]["exact"], true);
    assert!((run["at_time"]["abrasion_time"].as_f64().unwrap() - 300.0).abs() < 0.051);
    let drawn = script(
        "paper_figures.py",
        &[&work, "--out", &figs, "--at-detached", "6", "--at-time", "300"],
    );
    for k in [7, 8, 9, 10] {
        assert!(drawn.contains(&format!("paper_fig{k}.png")), "{drawn}");
        assert!(d.join(format!("figures/paper_fig{k}.png")).metadata().unwrap().len() > 10_000);
    }
    let md = at(d, "paper.md");
    let said = script("paper_verdicts.py", &[&data, "--markdown", &md, "--figures", &figs]);
    // the seven fixed verdicts, then the four supplementary ones (1b, 2b, 5b, 7b)
    assert_eq!(said.matches("verdict: ").count(), 11, "{said}");
    assert!(said.contains("\n5b. ") && said.contains("\n7b. "), "{said}");
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.contains("findings agree") && text.contains("Supplementary verdicts"), "{text}");
    assert_eq!(text.matches("![Fig.").count(), 4, "{text}");
    // crack_age.py finds the analysed state (a milestone before the final state, or the final state), the
    // attached spheres and the cracks on its own: it must count the cracks that `analyze`
    // counted, sample by sample
    let mut snaps = Vec::new();
    for seed in std::fs::read_dir(&work).unwrap() {
        let seed = seed.unwrap().path();
        for case in ["DiscreteBig", "LayerOfLittle", "DiscreteLittle", "LayerOfBig"] {
            for state in ["at_time_300.h5", "at_detached_6.h5"] {
                snaps.push(seed.join(case).join(state).display().to_string());
            }
        }
    }
    assert_eq!(snaps.len(), 16, "{snaps:?}");
    // and the final state of an abrasion, which the trajectory's frames do not hold whole
    for seed in std::fs::read_dir(&work).unwrap() {
        let case = seed.unwrap().path().join("LayerOfLittle");
        let (abrade, fin) = (case.join("abrade.h5"), case.join("final.h5"));
        let (abrade, fin) = (abrade.display().to_string(), fin.display().to_string());
        ssdem(&["analyze", &abrade, "-o", &fin, "--json", &fin.replace(".h5", ".json"), "--quiet"]);
        snaps.push(fin);
    }
    let args: Vec<&str> = snaps.iter().map(String::as_str).collect();
    // abraded_state.py finds every sample's compaction and abrasion: each starts with some
    // spheres detached and detaches more, to the study's N_d = 6 at least
    let state = script("abraded_state.py", &["--side", "12", "-k", "1", &work]);
    let row = state
        .lines()
        .find(|l| l.starts_with(&format!("| {work} |")))
        .unwrap_or_else(|| panic!("{state}"));
    let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
    assert_eq!(cells[1], "8", "{state}");
    let mean = |c: &str| c.split(' ').next().unwrap().parse::<f64>().unwrap_or_else(|_| panic!("{state}"));
    assert!(mean(cells[2]) + mean(cells[3]) >= 6.0, "{state}");
    assert!(
        cells[4].ends_with("(8)"),
        "every sample detached one sphere by the abrasion: {state}"
    );
    let ages = script("crack_age.py", &args);
    for h5 in &snaps {
        let json = h5.replace(".h5", ".json");
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let n = summary["n_cracks"].as_u64().unwrap();
        // the row ends its path with seed/case/state
        let tail: Vec<&str> = h5.rsplit('/').take(3).collect();
        let tail = format!("{}/{}/{}", tail[2], tail[1], tail[0]);
        let row = ages.lines().find(|l| l.contains(&tail));
        // a sample without a crack has no row
        if n > 0 {
            let row = row.unwrap_or_else(|| panic!("no row for {h5}:\n{ages}"));
            assert_eq!(row.split('|').nth(2).unwrap().trim(), n.to_string(), "{h5}: {row}");
            // and from the same positions: the summary's crack depth p90, recomputed
            let own: f64 = row.split('|').nth(9).unwrap().trim().parse().unwrap();
            let p90 = summary["crack_depth_p90"].as_f64().unwrap();
            assert!((own - p90).abs() < 2e-6, "{h5}: {own} against the summary's {p90}: {row}");
        } else {
            assert!(row.is_none(), "{h5}: no crack, but {row:?}");
        }
    }
}

/// `domain_study.py` calls 32 × 32 "within 10 %" of 48 × 48 only when the 90 % interval of
/// the relative difference lies inside ±10 %: on synthetic summaries, equal per-area damage
/// passes, an SSD thickness 30 % deeper at 48 fails, and a noisy metric is inconclusive; the
/// samples a verdict would need are a few for the settled metric and none for the failed one.
/// Bonded boxes of 48, 64 and 80 are each compared with 48 and with the next smaller box.
/// The summaries are kept in an archive that supplies the samples whose work directory is gone.
/// Over three bonded thicknesses, the cracks' least-squares line has the slope put in, and
/// the line against 1/thickness finds no bias where there is none; the thickness effect at
/// 64 x 64 is pooled with 48 x 48's.
#[test]
fn the_domain_study_judges_equivalence_by_its_interval() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let summary = |size: f64, k: usize, ssd: f64, decay_noise: f64| {
        let wobble = [0.0, 0.01, -0.01, 0.005, -0.005, 0.008, -0.008][k % 7];
        serde_json::json!({
            "n_silica": 4600, "n_detached": 151, "abrasion_time": 1800.0,
            "n_broken": 0.9 * size * size * (1.0 + wobble),
            "n_cracks": 0.5 * size * size * (1.0 - wobble),
            "ssd_thickness": ssd * (1.0 + wobble),
            "decay_length": 2.0 * (1.0 + decay_noise * [1.0, -1.0][k % 2]),
            "decay_fit_r2": 0.8
        })
    };
    let write = |path: std::path::PathBuf, v: serde_json::Value| {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, v.to_string()).unwrap();
    };
    for k in 1..=5 {
        write(
            d.join(format!("paper/LayerOfLittle/seed{k}.json")),
            serde_json::json!({"seed": k, "at_detached": summary(32.0, k, 8.0, 0.6)}),
        );
    }
    for k in 6..=10 {
        write(
            d.join(format!("work/domain32/seed{k}/at_detached_150.json")),
            summary(32.0, k, 8.0, 0.6),
        );
    }
    for k in 1..=6 {
        write(
            d.join(format!("work/domain48/seed{k}/at_detached_338.json")),
            summary(48.0, k, 10.4, 0.6),
        );
    }
    // bodies bonded at one pressure, three boxes: each box against 48 x 48 and against the
    // next smaller one, and the depths' scatter table (these summaries carry the keys)
    // bonded bodies 30, 50 and 70 thick leave 2 % more cracks per 10 R (the line through them)
    let thicker = |v: &mut serde_json::Value, thick: f64| {
        v["n_cracks"] = serde_json::json!(v["n_cracks"].as_f64().unwrap() * (1.0 + 0.02 * (thick - 50.0) / 10.0));
    };
    for (name, size, nd) in [("domain48t30u1", 48.0, 338), ("domain64u1", 64.0, 600), ("domain80u1", 80.0, 938)] {
        for k in 1..=4 {
            let mut v = summary(size, k, 10.0, 0.1);
            if name == "domain48t30u1" {
                thicker(&mut v, 30.0);
            }
            for (key, x) in [
                ("roughness_thickness", 2.0),
                ("ssd_depth_p90", 4.0),
                ("mean_surface", 1.4),
                ("crack_depth_p90", 4.2 + 0.1 * k as f64),
            ] {
                v[key] = serde_json::json!(x);
            }
            write(d.join(format!("work/{name}/seed{k}/at_detached_{nd}.json")), v);
        }
    }
    for (name, thick) in [("domain48t50u1", 50.0), ("domain48t70u1", 70.0)] {
        for k in 1..=4 {
            let mut v = summary(48.0, k, 10.0, 0.1);
            thicker(&mut v, thick);
            write(d.join(format!("work/{name}/seed{k}/at_detached_338.json")), v);
        }
    }
    // 64 x 64, 70 thick: 4 % more cracks than domain64u1 (left as 50 thick would be), so 30
    // against 70 is -3.8 % there and -7.7 % at 48 x 48
    for k in 1..=4 {
        let mut v = summary(64.0, k, 10.0, 0.1);
        thicker(&mut v, 70.0);
        write(d.join(format!("work/domain64t70u1/seed{k}/at_detached_600.json")), v);
    }
    let study = || {
        script(
            "domain_study.py",
            &[
                "--paper",
                &at(d, "paper"),
                "--work",
                &at(d, "work"),
                "--archive",
                &at(d, "archive"),
                "--csv",
                &at(d, "out/domain.csv"),
                "--figure",
                &at(d, "out/domain.png"),
            ],
        )
    };
    let said = study();
    // the cells of a metric's row: metric, the two sides, difference, interval, verdict,
    // samples per side that would settle it
    let cells = |label: &str| -> Vec<String> {
        let line = said
            .lines()
            .find(|l| l.starts_with(&format!("| {label}")))
            .unwrap_or_else(|| panic!("{said}"));
        line.trim().trim_matches('|').split('|').map(|c| c.trim().to_string()).collect()
    };
    let verdict = |label: &str| cells(label)[5].clone();
    assert_eq!(verdict("broken joints per R²"), "yes", "{said}");
    assert_eq!(verdict("cracks per R²"), "yes", "{said}");
    assert_eq!(verdict("SSD thickness"), "no", "{said}");
    assert_eq!(verdict("decay length"), "no", "{said}");
    assert!(said.contains("| -23."), "8 / 10.4 − 1 = −23 %:\n{said}");
    // settled already: a handful of samples would do; centred outside ±10 %: none would
    let needed: usize = cells("broken joints per R²")[6].parse().unwrap_or_else(|_| panic!("{said}"));
    assert!((2..=11).contains(&needed), "{said}");
    assert_eq!(cells("SSD thickness")[6], "–", "{said}");
    for pair in ["48 × 48 against 64 × 64", "48 × 48 against 80 × 80", "64 × 64 against 80 × 80"] {
        assert!(said.contains(&format!("Bonded at one pressure: {pair}")), "{pair}:\n{said}");
    }
    assert!(
        said.contains(
            "| 80 × 80 × 30, bonded at one pressure (4) | 2.00 (s.d. 0.00) | 4.00 (s.d. 0.00) | 1.40 (s.d. 0.00) | 4.45 (s.d. 0.13) |"
        ),
        "{said}"
    );
    let trend = said
        .lines()
        .find(|l| l.starts_with("| cracks per R² |") && l.contains("% ±"))
        .unwrap_or_else(|| panic!("{said}"));
    assert!(trend.contains("| 0.5 ± ") && trend.contains("(+2.0% ± 0."), "{trend}");
    // against 1/thickness: the broken joints, the same at every thickness, have no bias; the
    // cracks, 2 % more per 10 R, are fewer at 30 than in the infinitely thick limit
    let limit = |label: &str| -> Vec<String> {
        let line = said
            .lines()
            .skip_while(|l| !l.contains("y = a + b / thickness"))
            .find(|l| l.starts_with(&format!("| {label}")))
            .unwrap_or_else(|| panic!("{said}"));
        line.trim().trim_matches('|').split('|').map(|c| c.trim().to_string()).collect()
    };
    let broken = limit("broken joints per R²");
    assert!(broken[2].starts_with("+0.0% (") || broken[2].starts_with("-0.0% ("), "{broken:?}");
    assert!(limit("cracks per R²")[2].starts_with("-"), "{said}");
    // the thickness at 64 x 64, alone and pooled with 48 x 48's
    assert!(
        said.contains("64 × 64, bonded at one pressure: first body 30 thick against 70"),
        "{said}"
    );
    let pooled = said
        .lines()
        .find(|l| l.starts_with("| cracks per R² | -7.7%, -3.8% |"))
        .unwrap_or_else(|| panic!("{said}"));
    // equal scatter in both boxes: the pooled value is their mean, the heterogeneity their gap
    assert!(pooled.contains("| -5.8% |") && pooled.contains("| +3.8% ("), "{pooled}");
    // against 80 x 80 x 70: the boxes agree, so the combined error is the thickness's
    let combined = said
        .lines()
        .find(|l| l.starts_with("| cracks per R² | +0.0% | -5.8% | -5.8% |"))
        .unwrap_or_else(|| panic!("{said}"));
    assert!(said.contains("64 × 64 × 30 against 80 × 80 × 70"), "{combined}\n{said}");
    let csv = std::fs::read_to_string(d.join("out/domain.csv")).unwrap();
    assert_eq!(csv.lines().count(), 41);
    assert!(d.join("out/domain.png").metadata().unwrap().len() > 10_000);
    // every summary read is kept in the archive; a work directory lost since is read from it,
    // and the study says the same
    assert!(d.join("archive/domain80u1/seed4.json").exists());
    std::fs::remove_dir_all(d.join("work/domain80u1")).unwrap();
    std::fs::remove_dir_all(d.join("work/domain48")).unwrap();
    assert_eq!(study(), said);
    assert_eq!(std::fs::read_to_string(d.join("out/domain.csv")).unwrap(), csv);
}

/// `abraded_study.py` compares thicknesses at equal abrasion (N_d − N_d0) and beside it at
/// one N_d, for the same samples: synthetic 30-thick summaries with 5 % more broken joints
/// per area at equal abrasion and 9 % more at N_d = 338 give those differences. The summaries
/// read are archived and supply the samples once their work directory is gone.
#[test]
fn the_abraded_study_compares_thicknesses_at_equal_abrasion() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let write = |name: &str, seed: usize, file: &str, broken: f64| {
        let wobble = [0.01, -0.01, 0.02, -0.02][seed % 4];
        let s = serde_json::json!({
            "n_broken": broken * 48.0 * 48.0 * (1.0 + wobble),
            "n_cracks": if name.contains("t30") { 0.56 } else { 0.5 } * 48.0 * 48.0,
            "decay_length_ml": 2.5 * (1.0 - wobble),
            "crack_depth_p90": 4.0 * (1.0 + wobble),
            "n_detached_at_abrade_start": if name.contains("t30") { 52 } else { 109 },
        });
        let f = d.join("work").join(name).join(format!("seed{seed}")).join(file);
        std::fs::create_dir_all(f.parent().unwrap()).unwrap();
        std::fs::write(f, s.to_string()).unwrap();
    };
    for seed in 1..=4 {
        write("domain48t70u1", seed, "at_abraded_168.json", 0.70);
        write("domain48t30u1", seed, "at_abraded_168.json", 0.735);
        write("domain48t110u1", seed, "at_abraded_168.json", 0.68);
        write("domain48t70u1", seed, "at_detached_338.json", 0.78);
        write("domain48t30u1", seed, "at_detached_338.json", 0.8502);
    }
    let args = ["--work", &at(d, "work"), "--archive", &at(d, "archive"), "-k", "168"];
    let check = |out: &str| {
        let against_70 = out.split("30 thick against 70 thick (").nth(1).unwrap_or_else(|| panic!("{out}"));
        let row = against_70
            .lines()
            .find(|l| l.starts_with("| broken joints per R²"))
            .unwrap_or_else(|| panic!("{out}"));
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        assert_eq!((cells[1], cells[4]), ("+5.0%", "+9.0%"), "{out}");
        assert!(out.contains("| 30 (4) | 52 ± 0 |"), "{out}");
    };
    check(&script("abraded_study.py", &args));
    // --pool: 30 thick against the 70- and 110-thick samples together (mean 0.69 per R²)
    let pooled: Vec<&str> = args.iter().copied().chain(["--pool", "70,110"]).collect();
    let out = script("abraded_study.py", &pooled);
    let table = out
        .split("30 thick against 70 and 110 thick together (8 samples)")
        .nth(1)
        .unwrap_or_else(|| panic!("{out}"));
    let row = table.lines().find(|l| l.starts_with("| broken joints per R²")).unwrap();
    assert!(row.starts_with("| broken joints per R² | +6.5% |"), "{row}");
    assert!(
        out.contains("110 thick against 70 thick") && out.contains("| broken joints per R² | -2.9% |"),
        "{out}"
    );
    // --looks 3: the pooled verdict again at 1 - 0.10/3 (96.7 %), the same centre, a wider
    // interval on both sides; a count below one is refused
    let interval = |row: &str| -> (f64, f64) {
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        let (lo, hi) = cells[2].split_once(" … ").unwrap_or_else(|| panic!("{row}"));
        let pct = |s: &str| s.trim_end_matches('%').parse::<f64>().unwrap_or_else(|_| panic!("{row}"));
        (pct(lo), pct(hi))
    };
    let looks: Vec<&str> = pooled.iter().copied().chain(["--looks", "3"]).collect();
    let out = script("abraded_study.py", &looks);
    let wide = out.split("| 96.7 % interval |").nth(1).unwrap_or_else(|| panic!("{out}"));
    let wide_row = wide.lines().find(|l| l.starts_with("| broken joints per R²")).unwrap();
    assert!(wide_row.starts_with("| broken joints per R² | +6.5% |"), "{wide_row}");
    let ((lo90, hi90), (lo97, hi97)) = (interval(row), interval(wide_row));
    assert!(lo97 < lo90 && hi97 > hi90, "{row}\n{wide_row}");
    // --power: the chance that a fresh study shows each metric within 10 %. At 400 a side the
    // broken joints (+6.5 %, spread 1.6 %) always pass, the cracks (+12 %) never, so all four
    // never; the bootstrap draws are seeded, so the table is the same at every run
    let power: Vec<&str> = pooled.iter().copied().chain(["--power", "4,400"]).collect();
    let out = script("abraded_study.py", &power);
    let table = out.split("Chance that a fresh study").nth(1).unwrap_or_else(|| panic!("{out}"));
    assert!(table.contains("| 4 | "), "{table}");
    assert!(table.contains("| 400 | 100% | 0% | 100% | 100% | 0% |"), "{table}");
    assert_eq!(script("abraded_study.py", &power), out);
    // without --pool the reference thickness alone is the other side (30 against 70: broken
    // joints +5 %, cracks +12 %), and --widen (spreads × sqrt(m/(m−1))) says so in the title
    let alone: Vec<&str> = args.iter().copied().chain(["--power", "400", "--widen"]).collect();
    let out = script("abraded_study.py", &alone);
    let table = out
        .split("Chance that a fresh study of n samples a side shows 30 thick within 10 % of 70 thick")
        .nth(1)
        .unwrap_or_else(|| panic!("{out}"));
    assert!(table.contains("from 4 and 4 samples, spreads widened"), "{table}");
    assert!(table.contains("| 400 | 100% | 0% | 100% | 100% | 0% |"), "{table}");
    let zero: Vec<&str> = pooled.iter().copied().chain(["--looks", "0"]).collect();
    let refused = std::process::Command::new(python())
        .arg(format!("{}/scripts/abraded_study.py", env!("CARGO_MANIFEST_DIR")))
        .args(&zero)
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--looks: expected a count of at least 1, got 0"));
    // the figure's curves: kept as ARCHIVE/NAME/curves/seedS.csv (from each sample's
    // abrade.h5 when there is one), read back from there
    for (name, d0) in [("domain48t70u1", 109), ("domain48t30u1", 52)] {
        for seed in 1..=2 {
            let rows: String = (0..=200).map(|k| format!("{},{}\n", d0 + k, 7 * k + seed)).collect();
            let f = d.join("archive").join(name).join("curves").join(format!("seed{seed}.csv"));
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(f, format!("# N_d0 = {d0}\ndetached,broken\n{rows}")).unwrap();
        }
    }
    let png = d.join("abraded.png");
    let png_arg = at(d, "abraded.png");
    // (with the pool's differences drawn as squares)
    let with_figure: Vec<&str> = args.iter().copied().chain(["--figure", &png_arg, "--pool", "70,110"]).collect();
    check(&script("abraded_study.py", &with_figure));
    assert!(png.metadata().unwrap().len() > 10_000);
    std::fs::remove_dir_all(d.join("work")).unwrap();
    // from the archive alone: the equal-abrasion samples (domain_study.py's archive holds
    // the N_d = 338 ones, which this one does not write)
    let out = script("abraded_study.py", &args);
    assert!(out.contains("| 30 (4) |") && out.contains("| +5.0% |"), "{out}");
}

/// The paper's verdicts are computed, not counted: on synthetic ensembles with known answers
/// each criterion agrees on the base and turns to "disagree" on its own perturbation
/// (tests/py/test_paper_verdicts.py).
#[test]
fn paper_verdicts_follow_their_criteria() {
    let text = py_test("test_paper_verdicts.py");
    assert!(text.contains(": ok"), "{text}");
}

/// The study scripts' intervals against simulation: `domain_study.py`'s Welch intervals cover
/// at their level, and its box-and-thickness combination counts the covariance of two
/// effects measured on the same samples (tests/py/test_study_stats.py).
#[test]
fn study_intervals_match_their_scatter() {
    let text = py_test("test_study_stats.py");
    assert!(text.contains("test_cluster_robust_errors_are_the_cr1_sandwich: ok"), "{text}");
}

/// The fresh thickness study stays one look: `scripts/fresh_study.py` prints no metric before
/// its 140 samples are archived, runs them in its fixed order and archives each once,
/// replaces a failed sample by rule, refuses summaries of another state or scene, and looks
/// with abraded_study's intervals (tests/py/test_fresh_study.py).
#[test]
fn the_fresh_study_prints_no_metric_before_its_one_look() {
    let text = py_test("test_fresh_study.py");
    assert!(text.contains(": ok"), "{text}");
}

/// Runs the script test `tests/py/NAME` with [`python`]; asserts that it succeeded and
/// returns its output (each of its tests prints "NAME: ok").
fn py_test(name: &str) -> String {
    let path = format!("{}/tests/py/{name}", env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new(python()).arg(&path).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{path}: {text}");
    // every test the file defines (`def test_…`, run by its main) ran and passed
    let defined = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("def test_"))
        .count();
    assert!(
        defined == 0 || text.matches(": ok").count() == defined,
        "{path}: {defined} tests defined\n{text}"
    );
    text
}
