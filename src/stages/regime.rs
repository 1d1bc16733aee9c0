//! Regime checks at the start of every stepping stage (MODEL.md, "Conditions the run must
//! report and enforce"; paper eq. 15–17): the time step against the stability limit of the
//! lightest free sphere with its stiffest coordination, translation and rotation
//! ([`crate::physics::Laws::stability_limit`]), and the overlaps the loading implies —
//! dynamic δ̄_o = V̄ (eq. 16), static δ̄_c = P̄ and adhesive δ̄_eq = γ̄ (eq. 17). A time step
//! beyond the limit is refused unless `--force`; overlaps that are not ≪ 1 are warned about.

use super::Common;
use crate::error::{bail, Result};
use crate::model::System;
use crate::physics::Laws;
use crate::scene::Scene;

/// Coordination assumed at least (close packing); a sphere with more joints counts those.
pub const MIN_COORDINATION: f64 = 12.0;

/// What the checks found.
#[derive(Clone, Debug, PartialEq)]
pub struct Regime {
    /// The time step.
    pub dt: f64,
    /// The stability limit.
    pub limit: f64,
    /// Mass of the lightest free sphere.
    pub lightest: f64,
    /// Coordination used (the most joints of any sphere, at least [`MIN_COORDINATION`]).
    pub coordination: f64,
    /// Warnings (eq. 16–17 not satisfied), with their numbers.
    pub warnings: Vec<String>,
    /// The one-line report.
    pub report: String,
}

/// Most joints held by one sphere.
fn max_joints(sys: &System) -> usize {
    let mut count = vec![0usize; sys.particles.len()];
    for p in &sys.joints.pairs {
        count[p[0] as usize] += 1;
        count[p[1] as usize] += 1;
    }
    count.into_iter().max().unwrap_or(0)
}

/// Evaluates the regime of `stage` (its loading: P̄ of compaction or abrasion, the ceiling
/// pressure of sintering; V̄ of abrasion).
pub fn evaluate(stage: &str, s: &Scene, sys: &System) -> Regime {
    let laws = Laws::from_scene(s);
    let lightest = sys.particles.lightest_free();
    let coordination = (max_joints(sys) as f64).max(MIN_COORDINATION);
    let limit = laws.stability_limit(lightest, coordination);
    let dt = s.integration.dt;
    let (v, p) = match stage {
        "sinter" => (0.0, s.sinter.max_pressure),
        "compact" => (s.compact.approach_speed, s.compact_pressure()),
        _ => (s.abrade.velocity, s.abrade.pressure),
    };
    let mut warnings = crate::scene::validate::regime_warnings(s);
    if stage == "sinter" && p > 1e-3 {
        warnings.push(format!(
            "sinter.max_pressure = {p:e} is not ≪ 1 (eq. 17): static overlaps are not negligible"
        ));
    }
    if stage != "abrade" {
        // only abrasion drives at V̄ and P̄; the other stages report their own loading
        warnings.retain(|w| !w.starts_with("V̄") && !w.starts_with("P̄"));
    }
    if stage == "compact" && p > 1e-3 {
        warnings.push(format!(
            "compact: the compaction pressure P̄ = {p:e} (compact.pressure, else abrade.pressure) is not ≪ 1 (eq. 17): static overlaps are not negligible"
        ));
    }
    let report = format!(
        "{stage}: dt = {dt} against the stability limit {limit:.3} (lightest free sphere M = {lightest:.3}, {coordination} neighbours, translation and rotation, α = {}); overlaps implied: δ̄_o = V̄ = {v:.1e}, δ̄_c = P̄ = {p:.1e}, δ̄_eq = γ̄ = {:.1e}{}",
        laws.alpha,
        laws.gamma,
        if warnings.is_empty() { " (all ≪ 1)" } else { "" }
    );
    Regime {
        dt,
        limit,
        lightest,
        coordination,
        warnings,
        report,
    }
}

/// Prints the regime (unless `--quiet`) and its warnings; refuses a time step beyond the
/// stability limit unless `--force`.
pub fn check(stage: &str, s: &Scene, sys: &System, c: &Common) -> Result<Regime> {
    let r = evaluate(stage, s, sys);
    c.say(&r.report);
    for w in &r.warnings {
        crate::say!("warning: {w}");
    }
    if r.dt > r.limit && r.limit.is_finite() {
        if c.unstable {
            crate::say!(
                "warning: {stage}: dt = {} exceeds the stability limit {:.3}; running anyway (--force)",
                r.dt,
                r.limit
            );
        } else {
            bail!(
                "{stage}: integration.dt = {} exceeds the stability limit {:.3} of the lightest free sphere (M = {:.3}, {} neighbours, α = {}); use --set integration.dt={:.3} or less, or --force to run anyway",
                r.dt,
                r.limit,
                r.lightest,
                r.coordination,
                s.contact.damping,
                0.9 * r.limit
            );
        }
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Species;

    fn one_sphere(r: f64) -> System {
        let mut sys = System::default();
        sys.particles.push([0.0; 3], r, Species::Silica, -1);
        sys
    }

    #[test]
    fn the_limit_follows_the_lightest_sphere_and_the_damping() {
        let s = Scene::default();
        let a = evaluate("abrade", &s, &one_sphere(1.0));
        // ω² = 12·(1 + 1 + 2.5)/1, limit = 2/ω · (√1.09 − 0.3)
        let want = 2.0 / (12.0f64 * 4.5).sqrt() * ((1.09f64).sqrt() - 0.3);
        assert!((a.limit - want).abs() < 1e-12, "{} against {want}", a.limit);
        let b = evaluate("abrade", &s, &one_sphere(0.5));
        assert!((b.limit / a.limit - 0.125f64.sqrt()).abs() < 1e-12, "scales with √M");
        assert!(a.warnings.is_empty(), "{:?}", a.warnings);
    }

    #[test]
    fn a_large_step_is_refused_unless_forced() {
        let mut s = Scene::default();
        s.integration.dt = 0.5;
        let quiet = Common {
            quiet: true,
            ..Default::default()
        };
        let e = check("abrade", &s, &one_sphere(1.0), &quiet).unwrap_err().to_string();
        assert!(
            e.contains("integration.dt = 0.5 exceeds the stability limit") && e.contains("--force"),
            "{e}"
        );
        // overwriting an output (what `ssdem run` does for a stage not up to date) is not
        // leave to run an unstable step
        let overwrite = Common {
            force: true,
            ..quiet.clone()
        };
        assert!(check("abrade", &s, &one_sphere(1.0), &overwrite).is_err());
        let forced = Common { unstable: true, ..quiet };
        assert!(check("abrade", &s, &one_sphere(1.0), &forced).is_ok());
    }

    #[test]
    fn loading_beyond_eq_16_17_is_warned_about() {
        let mut s = Scene::default();
        s.abrade.velocity = 0.2;
        s.contact.adhesion = 0.01;
        let r = evaluate("abrade", &s, &one_sphere(1.0));
        assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
        assert!(r.report.contains("δ̄_o = V̄ = 2.0e-1"), "{}", r.report);
        // compaction under a pressure not ≪ 1 (its own, or the abrasion's it defaults to)
        let mut s = Scene::default();
        assert!(evaluate("compact", &s, &one_sphere(1.0)).warnings.is_empty());
        s.compact.pressure = Some(0.01);
        let w = evaluate("compact", &s, &one_sphere(1.0)).warnings;
        assert!(w.len() == 1 && w[0].contains("compaction pressure P̄ = 1e-2"), "{w:?}");
        s.compact.pressure = None;
        s.abrade.pressure = 0.01;
        assert_eq!(evaluate("compact", &s, &one_sphere(1.0)).warnings.len(), 1);
    }
}
