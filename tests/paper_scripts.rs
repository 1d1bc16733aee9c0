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
    // the seven fixed verdicts, then the three supplementary ones (1b, 2b, 7b)
    assert_eq!(said.matches("verdict: ").count(), 10, "{said}");
    assert!(said.contains("\n7b. "), "{said}");
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.contains("findings agree") && text.contains("Supplementary verdicts"), "{text}");
    assert_eq!(text.matches("![Fig.").count(), 4, "{text}");
}
