//! Validation of a resolved scene: non-physical values are refused with the key and what
//! was expected; the paper's regime conditions (eq. 15–17) are reported as warnings.

use super::Scene;
use crate::error::{bail, Result};

/// Converts the SI inputs of [`super::units::Units`] into the dimensionless keys, then clears
/// them so that a later `--set` on the dimensionless key is not overridden.
pub fn apply_si(s: &mut Scene) {
    if let Some(p) = s.units.pressure_pa.take() {
        s.abrade.pressure = s.units.pressure_to_dimless(p);
    }
    if let Some(v) = s.units.velocity_m_s.take() {
        s.abrade.velocity = s.units.velocity_to_dimless(v);
    }
    if s.units.yield_from_stress {
        s.joint.yield_force = s.units.yield_force();
        s.units.yield_from_stress = false;
    }
}

/// Refuses SI inputs that cannot be converted, each under its own key (`units.pressure_pa`,
/// `units.velocity_m_s`, and the material constants the conversions divide by), before
/// [`apply_si`] replaces the dimensionless keys with them.
pub fn check_si(u: &super::units::Units) -> Result<()> {
    let mut errs: Vec<String> = Vec::new();
    if let Some(p) = u.pressure_pa {
        if !(p.is_finite() && p >= 0.0) {
            errs.push(format!("units.pressure_pa = {p}: expected a pressure in Pa >= 0"));
        }
    }
    if let Some(v) = u.velocity_m_s {
        if !v.is_finite() {
            errs.push(format!("units.velocity_m_s = {v}: expected a finite speed in m/s"));
        }
    }
    let pos = |x: f64| x.is_finite() && x > 0.0;
    for (key, x, what) in [
        ("units.young_modulus", u.young_modulus, "a modulus in Pa > 0"),
        ("units.density", u.density, "a density in kg/m³ > 0"),
        ("units.packing", u.packing, "a volume fraction > 0"),
    ] {
        if !pos(x) {
            errs.push(format!("{key} = {x}: expected {what}, to convert the SI inputs"));
        }
    }
    if u.yield_from_stress && !pos(u.yield_stress) {
        errs.push(format!(
            "units.yield_stress = {}: expected a stress in Pa > 0 (units.yield_from_stress is true)",
            u.yield_stress
        ));
    }
    if !errs.is_empty() {
        bail!("{}", errs.join("; "));
    }
    Ok(())
}

/// Refuses non-physical scenes, listing every problem found ([`problems`]).
pub fn validate(s: &Scene) -> Result<()> {
    let errs: Vec<String> = problems(s).into_iter().map(|(_, text)| text).collect();
    if errs.is_empty() {
        Ok(())
    } else {
        bail!("invalid scene: {}", errs.join("; "))
    }
}

/// The largest body `generate` builds: about 1 kB per sphere while stepping, so 1e8 spheres
/// already ask for some 100 GB.
pub const MAX_SPHERES: f64 = 1e8;

/// Every non-physical value of a scene: (the key, or keys joined by `/`, and
/// "KEY = VALUE: expected WHAT").
pub fn problems(s: &Scene) -> Vec<(String, String)> {
    let mut errs: Vec<(String, String)> = Vec::new();
    let mut need = |ok: bool, key: &str, expected: &str, got: String| {
        if !ok {
            errs.push((key.to_string(), format!("{key} = {got}: expected {expected}")));
        }
    };
    let pos = |x: f64| x.is_finite() && x > 0.0;
    need(pos(s.domain.lx), "domain.lx", "a length > 0", s.domain.lx.to_string());
    need(pos(s.domain.ly), "domain.ly", "a length > 0", s.domain.ly.to_string());
    need(
        pos(s.silica.thickness),
        "silica.thickness",
        "a length > 0",
        s.silica.thickness.to_string(),
    );
    need(
        s.silica.radius_std.is_finite() && (0.0..0.3).contains(&s.silica.radius_std),
        "silica.radius_std",
        "a spread in [0, 0.3)",
        s.silica.radius_std.to_string(),
    );
    need(
        s.silica.radius_clip.is_finite() && s.silica.radius_clip >= 0.0,
        "silica.radius_clip",
        "a number of standard deviations >= 0",
        s.silica.radius_clip.to_string(),
    );
    // generate draws radii in 1 ± clip·std: the smallest must stay a sphere
    need(
        s.silica.radius_clip * s.silica.radius_std < 1.0 || s.silica.radius_std == 0.0,
        "silica.radius_clip",
        "with silica.radius_std, a smallest radius 1 − radius_clip·radius_std > 0",
        format!(
            "{} (radius_std {}: smallest radius {})",
            s.silica.radius_clip,
            s.silica.radius_std,
            1.0 - s.silica.radius_clip * s.silica.radius_std
        ),
    );
    need(
        s.silica.packing > 0.0 && s.silica.packing <= 0.74,
        "silica.packing",
        "a solid fraction in (0, 0.74]",
        s.silica.packing.to_string(),
    );
    need(
        // below 0.01 the loose box would be a hundred times the body's height
        s.silica.loose_packing >= 0.01 && s.silica.loose_packing <= 0.4 && s.silica.loose_packing < s.silica.packing,
        "silica.loose_packing",
        "a solid fraction in [0.01, 0.4] below silica.packing",
        s.silica.loose_packing.to_string(),
    );
    need(
        matches!(s.silica.order.as_str(), "morton" | "insertion"),
        "silica.order",
        "\"morton\" or \"insertion\"",
        format!("{:?}", s.silica.order),
    );
    need(
        pos(s.silica.top_layer),
        "silica.top_layer",
        "a length > 0",
        s.silica.top_layer.to_string(),
    );
    need(
        pos(s.contact.stiffness),
        "contact.stiffness",
        "a stiffness > 0",
        s.contact.stiffness.to_string(),
    );
    need(
        (0.0..1.0).contains(&s.contact.damping),
        "contact.damping",
        "a damping coefficient in [0, 1)",
        s.contact.damping.to_string(),
    );
    need(
        s.contact.adhesion.is_finite() && s.contact.adhesion >= 0.0,
        "contact.adhesion",
        "a force >= 0",
        s.contact.adhesion.to_string(),
    );
    need(
        crate::engine::Scheme::from_name(&s.integration.scheme).is_some(),
        "integration.scheme",
        "\"verlet\" or \"euler\"",
        format!("{:?}", s.integration.scheme),
    );
    need(
        s.contact.friction.is_finite() && s.contact.friction >= 0.0,
        "contact.friction",
        "a friction coefficient >= 0",
        s.contact.friction.to_string(),
    );
    need(
        pos(s.contact.friction_velocity),
        "contact.friction_velocity",
        "a speed > 0",
        s.contact.friction_velocity.to_string(),
    );
    need(
        pos(s.joint.normal_stiffness),
        "joint.normal_stiffness",
        "a stiffness > 0",
        s.joint.normal_stiffness.to_string(),
    );
    need(
        s.joint.shear_stiffness.is_finite() && s.joint.shear_stiffness >= 0.0,
        "joint.shear_stiffness",
        "a stiffness >= 0",
        s.joint.shear_stiffness.to_string(),
    );
    need(
        pos(s.joint.yield_force),
        "joint.yield_force",
        "a force > 0",
        s.joint.yield_force.to_string(),
    );
    need(
        s.joint.bond_gap.is_finite() && s.joint.bond_gap >= 0.0,
        "joint.bond_gap",
        "a gap >= 0",
        s.joint.bond_gap.to_string(),
    );
    need(
        pos(s.integration.dt),
        "integration.dt",
        "a time step > 0",
        s.integration.dt.to_string(),
    );
    need(
        pos(s.integration.skin),
        "integration.skin",
        "a length > 0",
        s.integration.skin.to_string(),
    );
    need(
        (1..=4).contains(&s.abrasive.spheres_per_grain),
        "abrasive.spheres_per_grain",
        "1, 2, 3 or 4",
        s.abrasive.spheres_per_grain.to_string(),
    );
    need(
        pos(s.abrasive.sphere_diameter),
        "abrasive.sphere_diameter",
        "a diameter > 0",
        s.abrasive.sphere_diameter.to_string(),
    );
    need(
        s.joint.abrasive_law == "spring" || s.joint.abrasive_law == "midpoint",
        "joint.abrasive_law",
        "\"spring\" or \"midpoint\"",
        format!("{:?}", s.joint.abrasive_law),
    );
    need(
        s.abrasive.orientation == "flat" || s.abrasive.orientation == "random",
        "abrasive.orientation",
        "\"flat\" or \"random\"",
        format!("{:?}", s.abrasive.orientation),
    );
    need(
        pos(s.tool.sphere_diameter),
        "tool.sphere_diameter",
        "a diameter > 0",
        s.tool.sphere_diameter.to_string(),
    );
    if let Some(m) = s.upper.mass {
        need(pos(m), "upper.mass", "a mass > 0 or null", m.to_string());
    }
    need(
        s.abrade.pressure.is_finite() && s.abrade.pressure >= 0.0,
        "abrade.pressure",
        "a pressure >= 0",
        s.abrade.pressure.to_string(),
    );
    if let Some(p) = s.compact.pressure {
        need(
            p.is_finite() && p >= 0.0,
            "compact.pressure",
            "a pressure >= 0 or null",
            p.to_string(),
        );
    }
    need(
        s.abrade.velocity.is_finite(),
        "abrade.velocity",
        "a finite velocity",
        s.abrade.velocity.to_string(),
    );
    need(
        pos(s.sinter.wall_speed),
        "sinter.wall_speed",
        "a speed > 0",
        s.sinter.wall_speed.to_string(),
    );
    need(
        s.sinter.drag.is_finite() && s.sinter.drag >= 0.0,
        "sinter.drag",
        "a rate >= 0",
        s.sinter.drag.to_string(),
    );
    need(
        pos(s.sinter.max_pressure),
        "sinter.max_pressure",
        "a pressure > 0",
        s.sinter.max_pressure.to_string(),
    );
    need(
        s.sinter.unload_check_every > 0,
        "sinter.unload_check_every",
        "a number of steps > 0",
        s.sinter.unload_check_every.to_string(),
    );
    need(
        s.output.series_every > 0,
        "output.series_every",
        "a number of steps > 0",
        s.output.series_every.to_string(),
    );
    need(
        s.output.max_frames >= 2,
        "output.max_frames",
        "a number of frames ≥ 2",
        s.output.max_frames.to_string(),
    );
    // each milestone once: a repeat would keep the same state twice under one name
    let distinct = |v: &[usize]| v.iter().collect::<std::collections::BTreeSet<_>>().len() == v.len();
    need(
        s.output.milestones_detached.iter().all(|&n| n > 0) && distinct(&s.output.milestones_detached),
        "output.milestones_detached",
        "distinct counts of detached particles > 0",
        format!("{:?}", s.output.milestones_detached),
    );
    need(
        s.output.milestones_abraded.iter().all(|&n| n > 0) && distinct(&s.output.milestones_abraded),
        "output.milestones_abraded",
        "distinct counts of particles detached by the abrasion > 0",
        format!("{:?}", s.output.milestones_abraded),
    );
    need(
        s.output.milestones_time.iter().all(|&t| t.is_finite() && t > 0.0)
            && s.output
                .milestones_time
                .iter()
                .enumerate()
                .all(|(k, t)| !s.output.milestones_time[..k].contains(t)),
        "output.milestones_time",
        "distinct abrasion times > 0",
        format!("{:?}", s.output.milestones_time),
    );
    need(
        s.compact.check_every > 0,
        "compact.check_every",
        "a number of steps > 0",
        s.compact.check_every.to_string(),
    );
    // thresholds, margins and rates that are off at 0 and meaningless below it
    let non_neg = |x: f64| x.is_finite() && x >= 0.0;
    for (key, x, what) in [
        ("sinter.bond_pressure", s.sinter.bond_pressure, "a pressure >= 0"),
        ("sinter.rest_kinetic", s.sinter.rest_kinetic, "an energy >= 0"),
        ("compact.rest_kinetic", s.compact.rest_kinetic, "an energy >= 0"),
        ("compact.rest_speed", s.compact.rest_speed, "a speed >= 0"),
        ("compact.rest_force", s.compact.rest_force, "a relative imbalance >= 0"),
        ("compact.gap_margin", s.compact.gap_margin, "a clearance >= 0"),
        ("compact.approach_speed", s.compact.approach_speed, "a speed >= 0 (0: no cap)"),
        ("compact.wall_drag", s.compact.wall_drag, "a drag rate >= 0 (0: none)"),
    ] {
        need(non_neg(x), key, what, format!("{x:?}"));
    }
    for (key, x, what) in [
        ("units.young_modulus", s.units.young_modulus, "a modulus in Pa > 0"),
        ("units.density", s.units.density, "a density in kg/m³ > 0"),
        ("units.yield_stress", s.units.yield_stress, "a stress in Pa > 0"),
    ] {
        need(pos(x), key, what, format!("{x:?}"));
    }
    need(
        s.units.packing > 0.0 && s.units.packing <= 1.0,
        "units.packing",
        "a volume fraction in (0, 1]",
        s.units.packing.to_string(),
    );
    if let Some(r) = s.units.radius_m {
        need(pos(r), "units.radius_m", "a radius in metres > 0", r.to_string());
    }
    // a bin of 1e-3 R already resolves less than any sphere; finer ones only cost memory
    need(
        s.analyze.bin.is_finite() && s.analyze.bin >= 1e-3,
        "analyze.bin",
        "a bin width >= 0.001",
        format!("{:?}", s.analyze.bin),
    );
    need(
        s.analyze.bulk_fraction > 0.0 && s.analyze.bulk_fraction <= 1.0,
        "analyze.bulk_fraction",
        "a fraction in (0, 1]",
        s.analyze.bulk_fraction.to_string(),
    );
    let rmax = 1.0 + s.silica.radius_std * s.silica.radius_clip;
    let biggest = (2.0 * rmax).max(s.abrasive.sphere_diameter).max(s.tool.sphere_diameter);
    // (a length that is no length at all was refused above: these follow only from valid ones)
    let lengths = pos(s.domain.lx) && pos(s.domain.ly);
    let roomy = s.domain.lx >= 3.0 * biggest && s.domain.ly >= 3.0 * biggest;
    need(
        !lengths || roomy,
        "domain.lx/domain.ly",
        &format!("at least 3 of the largest sphere diameters ({biggest})"),
        format!("{} × {}", s.domain.lx, s.domain.ly),
    );
    // a body thinner than one sphere has no joints to break (and a wall layer but no body)
    need(
        !pos(s.silica.thickness) || s.silica.thickness >= 2.0 * rmax,
        "silica.thickness",
        &format!("at least the largest silica sphere's diameter ({})", 2.0 * rmax),
        s.silica.thickness.to_string(),
    );
    // Grains must fit in one layer over the tool: their projected area at most twice the box.
    let d = s.abrasive.sphere_diameter;
    let grain_area = s.abrasive.spheres_per_grain as f64 * d * d;
    need(
        !(lengths && roomy) || s.abrasive.grains as f64 * grain_area <= 2.0 * s.domain.lx * s.domain.ly,
        "abrasive.grains",
        &format!(
            "grains that fit between tool and silica (at most {} of these)",
            (2.0 * s.domain.lx * s.domain.ly / grain_area).floor()
        ),
        s.abrasive.grains.to_string(),
    );
    // the body generate would build (radius about 1), before it asks for the memory
    let spheres = s.silica.packing * s.domain.lx * s.domain.ly * s.silica.thickness / (4.0 / 3.0 * std::f64::consts::PI);
    need(
        // (lengths that are no lengths were refused above)
        !(lengths && pos(s.silica.thickness)) || spheres <= MAX_SPHERES,
        "domain.lx/domain.ly/silica.thickness",
        &format!("a body of at most {MAX_SPHERES:.0e} spheres (about 1 kB each while stepping); this one would hold about {spheres:.1e}"),
        format!("{} × {} × {}", s.domain.lx, s.domain.ly, s.silica.thickness),
    );
    errs
}

/// The paper's regime conditions (eq. 15–17) as human-readable warnings (empty when met).
pub fn regime_warnings(s: &Scene) -> Vec<String> {
    let mut w = Vec::new();
    if s.abrade.velocity.abs() > 0.05 {
        w.push(format!(
            "V̄ = {:e} is not ≪ 1 (eq. 16): contact vibrations are not negligible",
            s.abrade.velocity
        ));
    }
    if s.abrade.pressure > 1e-3 {
        w.push(format!(
            "P̄ = {:e} is not ≪ 1 (eq. 17): static overlaps are not negligible",
            s.abrade.pressure
        ));
    }
    if s.contact.adhesion > 1e-3 {
        w.push(format!("γ̄ = {:e} is not ≪ 1 (eq. 17)", s.contact.adhesion));
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        validate(&Scene::default()).unwrap();
    }

    /// The default box carries Table 1's DiscreteBig (6 plates per 32 × 32) and a milestone
    /// at the paper's N_d = 150 per 32 × 32 (Fig. 10), scaled to its area, so that changing
    /// the box cannot leave the abrasive or the point of comparison behind.
    #[test]
    fn default_abrasive_and_milestone_scale_with_the_box() {
        let s = Scene::default();
        let per_paper_box = s.domain.lx * s.domain.ly / (32.0 * 32.0);
        assert_eq!(s.abrasive.grains as f64, 6.0 * per_paper_box);
        assert_eq!(s.abrasive.sphere_diameter, 4.0);
        let nd = 150.0 * per_paper_box;
        assert!(s.output.milestones_detached.iter().any(|&n| n as f64 == nd), "{nd}");
        // the load per plate stays near Table 1's 1.19e-3, below the yield force F̄_y
        let per_grain = s.abrade.pressure * s.domain.lx * s.domain.ly / s.abrasive.grains as f64;
        assert!(
            (per_grain / 1.19e-3 - 1.0).abs() < 0.01 && per_grain < s.joint.yield_force,
            "{per_grain}"
        );
    }

    #[test]
    fn bad_values_are_named() {
        let mut s = Scene::default();
        s.contact.damping = 1.0;
        s.integration.dt = 0.0;
        s.silica.packing = 0.8;
        let e = validate(&s).unwrap_err().to_string();
        assert!(
            e.contains("contact.damping") && e.contains("integration.dt") && e.contains("silica.packing"),
            "{e}"
        );
    }

    #[test]
    fn a_box_that_is_no_box_is_named_once_not_through_what_follows_from_it() {
        for lx in [-3.0, 0.0, f64::INFINITY] {
            let mut s = Scene::default();
            s.domain.lx = lx;
            let e = validate(&s).unwrap_err().to_string();
            assert!(e.contains(&format!("domain.lx = {lx}: expected a length > 0")), "{e}");
            assert!(!e.contains("domain.lx/domain.ly") && !e.contains("abrasive.grains"), "{e}");
        }
        // a box too small for its spheres is named, but not the grains that follow from it
        let mut s = Scene::default();
        s.domain.lx = 5.0;
        let e = validate(&s).unwrap_err().to_string();
        assert!(e.contains("domain.lx/domain.ly = 5 × 64") && !e.contains("abrasive.grains"), "{e}");
        // a box that holds its spheres but not its grains names the grains
        s.domain.lx = 12.0;
        s.abrasive.grains = 25;
        let e = validate(&s).unwrap_err().to_string();
        assert!(e.contains("abrasive.grains = 25") && !e.contains("domain.lx"), "{e}");
    }
}
