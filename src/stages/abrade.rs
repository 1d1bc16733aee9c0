//! `abrade` (§3): the tool moves along +x at V̄, the upper wall is pushed by P̄·A; joints
//! break and particles detach. Stops at the first of `--steps`, `--until-time`,
//! `--until-detached` and `--until-abraded` met, or with `--until-all` when every `--until-*`
//! holds (default: `abrade.steps`). Without `--steps`, `abrade.steps` also caps a run that
//! stops on `--until-*`, so that an unreachable target cannot run for ever; a run the cap
//! ends says so. After each step it records the milestones due (see
//! [`crate::model::milestones`]). A continuation (`abrade` on an `abrade` output) carries on
//! exactly where its input stopped. Checkpoints (see [`super::checkpoint`]) make a killed or
//! interrupted run resumable with `--resume`, with the same final bits.

use super::checkpoint::{self, Checkpointer};
use super::{check_stepping_output, engine_for, inputs_of, load, require_stage, save, Common};
use crate::engine::Drive;
use crate::error::{bail, Result};
use crate::model::milestones::{Now, Wanted};
use crate::model::{Status, System};
use crate::progress::Progress;
use crate::scene::Scene;
use std::path::Path;

/// When `abrade` stops.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stop {
    /// Number of steps of this command.
    pub steps: Option<u64>,
    /// Abrasion time (since the first `abrade` of this lineage started) to reach.
    pub until_time: Option<f64>,
    /// Number of detached particles N_d to reach.
    pub until_detached: Option<usize>,
    /// Number of particles detached by the abrasion, N_d − N_d0, to reach.
    pub until_abraded: Option<usize>,
    /// Stop only when every `until_*` condition given holds (`--until-all`); `steps` then
    /// caps the run.
    pub all: bool,
}

impl Stop {
    /// The `--until-*` targets in words ("N_d = 338 and N_d − N_d0 = 168").
    fn targets(&self) -> String {
        let t = [
            self.until_time.map(|t| format!("abrasion time {t}")),
            self.until_detached.map(|n| format!("N_d = {n}")),
            self.until_abraded.map(|n| format!("N_d − N_d0 = {n}")),
        ];
        let t: Vec<String> = t.into_iter().flatten().collect();
        t.join(if self.all { " and " } else { " or " })
    }

    /// The `--until-*` targets not reached at abrasion time `t` with `n_d` detached, `n_a` of
    /// them by the abrasion, in words: with `--until-all`, those still missing; otherwise
    /// all of them (the run would have stopped at the first one reached).
    fn unmet(&self, t: f64, n_d: usize, n_a: usize) -> String {
        if !self.all {
            return self.targets();
        }
        let t = [
            self.until_time.filter(|&u| t < u).map(|u| format!("abrasion time {u}")),
            self.until_detached.filter(|&m| n_d < m).map(|m| format!("N_d = {m}")),
            self.until_abraded.filter(|&m| n_a < m).map(|m| format!("N_d − N_d0 = {m}")),
        ];
        t.into_iter().flatten().collect::<Vec<_>>().join(" and ")
    }

    /// Whether the run stops now: `done` steps made by this command, abrasion time `t`
    /// (plus half a step, so that a time is reached by the step nearest to it), `n_d`
    /// detached, `n_a` of them by the abrasion.
    fn reached(&self, done: u64, t: f64, n_d: usize, n_a: usize) -> bool {
        let steps = self.steps.is_some_and(|m| done >= m);
        let conds = [
            self.until_time.map(|u| t >= u),
            self.until_detached.map(|m| n_d >= m),
            self.until_abraded.map(|m| n_a >= m),
        ];
        let mut given = conds.into_iter().flatten().peekable();
        if self.all && given.peek().is_some() {
            steps || given.all(|c| c)
        } else {
            steps || given.any(|c| c)
        }
    }
}

/// Refuses a compact output that did not come to rest (MODEL.md's compaction ends at rest
/// under P̄): with its wall still moving and its grains not carrying P̄·A, the abrasion would
/// begin with the body falling onto the grains, and the damage of that landing would be
/// counted as the abrasion's. The input is at rest if compact's rest test held
/// (`compact_calm` = 3). A file that does not record the test (FORMAT.md's names only) is at
/// rest if its upper wall is still (|v| < `compact.rest_speed`), its spheres are quiet
/// (kinetic energy per free sphere < `compact.rest_kinetic`) and its layer carries P̄·A
/// (within `compact.rest_force`) by the forces it stores.
fn require_rest(input: &Path, s: &Scene, sys: &System, in_pipeline: bool) -> Result<()> {
    if sys.compact_calm.is_some_and(|calm| calm >= 3) {
        return Ok(());
    }
    let load = s.compact_pressure() * sys.lx * sys.ly;
    let p = &sys.particles;
    let layer: f64 = (0..p.len())
        .filter(|&i| p.status[i] == Status::Layer as u8)
        .map(|i| p.force[i][2])
        .sum();
    let v = sys.walls.upper_vz;
    let calm = match sys.compact_calm {
        Some(calm) => format!("{calm} of 3 quiet rest checks in a row"),
        None => {
            let free = (0..p.len()).filter(|&i| p.is_free(i)).count().max(1);
            let ke = crate::integrate::kinetic_energy(p) / free as f64;
            if super::compact::quiet(s, ke, v.abs(), super::compact::imbalance(layer, load)) {
                return Ok(());
            }
            format!("no rest test recorded; ke/N {ke:.1e} (rest: < {:.0e})", s.compact.rest_kinetic)
        }
    };
    let what_to_do = if in_pipeline {
        "give the compact stage more steps (\"compact.max_steps\" in the pipeline's scene or the stage's \"set\") and run again".to_string()
    } else {
        format!(
            "continue the compaction first (ssdem compact {} -o OUT.h5 goes on from where it stopped; --set compact.max_steps=N gives it more steps), or pass --unrested to abrade it as it is (and again to resume that abrasion)",
            input.display()
        )
    };
    bail!(
        "{}: a compact output NOT at rest ({calm}; its upper wall moves at {v:.1e} (rest: |v| < {:.0e}) and its layer carries {:.1}% of P̄·A (rest: within {:.0}%)): the abrasion would begin with the body falling onto the grains; {what_to_do}",
        input.display(),
        s.compact.rest_speed,
        100.0 * layer / load.max(f64::MIN_POSITIVE),
        100.0 * s.compact.rest_force,
    )
}

/// `ssdem abrade IN.h5 -o OUT.h5 [--steps N] [--until-time T] [--until-detached N]
/// [--until-abraded N] [--until-all]`.
pub fn run(input: &Path, out: &Path, stop: Stop, c: &Common) -> Result<()> {
    let _lock = check_stepping_output(out, input, c)?;
    let _mcap_lock = super::live::check(input, out, c)?;
    let inp = load(input, "abrade", c)?;
    require_stage(input, &inp, "abrade", inputs_of("abrade").unwrap_or_default())?;
    let s = inp.snap.scene.clone();
    if inp.parent_stage == "compact" && !c.unrested {
        require_rest(input, &s, &inp.snap.sys, !c.pipeline_key.is_empty())?;
    }
    super::regime::check("abrade", &s, &inp.snap.sys, c)?;
    c.say(format!(
        "abrade: P̄ = {:e}, V̄ = {:e}, F̄_y = {:e}",
        s.abrade.pressure, s.abrade.velocity, s.joint.yield_force
    ));
    let drive = Drive {
        pressure: s.abrade.pressure,
        tool_velocity: s.abrade.velocity,
        recirculate: s.abrade.recirculate,
        ..Default::default()
    };
    // the default stop, and the cap of an --until-* run without --steps
    let capped = stop.steps.is_none();
    let stop = Stop {
        steps: stop.steps.or(Some(s.abrade.steps)),
        ..stop
    };
    let key = checkpoint::command_key("abrade", &inp.snap.provenance, &format!("{stop:?}"), &s);
    let mut snap = inp.snap;
    let mut start_step = snap.sys.step;
    // where the command started (N_d, N_bj, time), for its closing report: a checkpoint keeps it
    let mut began: Option<(usize, usize, f64)> = None;
    let mut resumed = false;
    if let Some((ck, s0, state)) = checkpoint::try_resume("abrade", out, &key, c)? {
        snap.sys = ck.sys;
        start_step = s0;
        resumed = true;
        began = serde_json::from_value(state["began"].clone()).ok();
    }
    let mut ck = Checkpointer::new(out, c.checkpoint_every, &key, start_step)?;
    c.in_pool(|| {
        let (mut e, s, prov) = engine_for(snap, drive);
        let continuing = e.sys.abrade_start.0 >= 0 && e.sys.step > e.sys.abrade_start.0;
        // N + M steps as a continuation equal N + M as one run, series included
        if continuing {
            e.sys.drop_closing_row(e.series_every);
        }
        let mut live = super::live::Live::start(c, &e.sys)?;
        if e.sys.abrade_start.0 < 0 {
            e.sys.abrade_start = (e.sys.step, e.sys.time);
            e.sys.abrade_start_detached = e.n_detached as i64;
        }
        if e.sys.abrade_start_detached < 0 && (stop.until_abraded.is_some() || !s.output.milestones_abraded.is_empty()) {
            bail!(
                "{}: holds no abrade_start_detached (N_d when its abrasion started) nor a series row at that step (abrade_start_step {}), so --until-abraded and output.milestones_abraded cannot be counted; continue from its compact snapshot instead",
                input.display(),
                e.sys.abrade_start.0
            );
        }
        let t_start = e.sys.abrade_start.1;
        // The tool velocity of the drive applies from the first step; nothing is recomputed.
        let done = |e: &crate::engine::Engine| (e.sys.step - start_step) as u64;
        let asked = stop.until_time.is_some() || stop.until_detached.is_some() || stop.until_abraded.is_some();
        let total = match (stop.steps, stop.until_time) {
            (Some(n), _) if !capped || !asked => Some(n),
            (_, Some(t)) if !stop.all || (stop.until_detached.is_none() && stop.until_abraded.is_none()) => {
                Some(done(&e) + ((t + t_start - e.sys.time) / s.integration.dt).ceil().max(0.0) as u64)
            }
            _ => None,
        };
        let bar = Progress::new("abrade", total, c.quiet);
        let (d0, b0, t0) = began.unwrap_or((e.n_detached, e.n_broken, e.sys.time));
        let loop_state = serde_json::json!({ "began": (d0, b0, t0) });
        let mut steps = 0u64;
        // spheres removed from the domain take no part: the rate counts the active ones
        let mut particle_steps = 0f64;
        // the steps this process runs (a resumed run's count starts at the checkpoint's)
        let run_from = e.sys.step;
        let half_dt = 0.5 * s.integration.dt;
        let wanted = Wanted {
            detached: &s.output.milestones_detached,
            abraded: &s.output.milestones_abraded,
            times: &s.output.milestones_time,
        };
        // Milestones a continuation asks for that its input had already passed unrecorded
        // (added to output.milestones_* since): their state is gone, so they are not recorded
        // at this run's first step as if reached there; `analyze --at-*` takes the nearest
        // frame for them, and says so.
        // where the abrasion stands, for the milestones
        let now = |e: &crate::engine::Engine| Now {
            detached: e.n_detached,
            abraded: e.sys.abraded(e.n_detached),
            abrasion_time: e.sys.abrasion_time(),
            half_dt,
        };
        let passed = if continuing {
            e.sys.milestones.due(wanted, now(&e))
        } else {
            Vec::new()
        };
        for m in &passed {
            crate::say!(
                "warning: abrade: {} holds no milestone {}, which its abrasion had passed already (N_d {}, abrasion time {:.1}); it is not recorded, and analyze --at-* will use the nearest frame",
                input.display(),
                m.label(),
                e.n_detached,
                e.sys.abrasion_time()
            );
        }
        loop {
            let abraded = e.sys.abraded(e.n_detached);
            if stop.reached(done(&e), e.sys.time - t_start + half_dt, e.n_detached, abraded) {
                break;
            }
            e.step();
            particle_steps += e.n_active as f64;
            for mark in e.sys.milestones.due(wanted, now(&e)).into_iter().filter(|m| !passed.contains(m)) {
                e.sys.record_milestone(mark, e.n_detached, e.n_broken);
                e.record_series();
            }
            live.after_step(&e.sys)?;
            steps += 1;
            let interrupted = ck.interrupted(e.sys.step);
            let saving = interrupted || ck.due(done(&e));
            // a checkpoint never holds a blown-up state
            // on absolute steps, so that a continued or resumed run checks the steps an
            // uninterrupted one does (and more, at its checkpoints)
            if saving || (e.sys.step as u64).is_multiple_of(super::HEALTH_EVERY) {
                super::check_blow_up("abrade", out, &e, &s, &prov).inspect_err(|_| bar.finish_quiet())?;
            }
            if saving {
                ck.write_with(&e, &s, &prov, loop_state.clone())?;
            }
            if interrupted {
                bar.finish();
                return Err(checkpoint::interrupted_error("abrade", e.sys.step, ck.path(), c));
            }
            if steps.is_multiple_of(500) {
                bar.update(done(&e), format!("N_d {}  N_bj {}", e.n_detached, e.n_broken));
            }
        }
        let wall = bar.finish();
        if asked && !resumed && e.sys.step == run_from {
            crate::say!(
                "warning: abrade: {} had reached {} already: no step was taken, and {} holds its state",
                input.display(),
                stop.targets(),
                out.display()
            );
        }
        // the last steps since the last check (a stop condition or --steps ends the loop anywhere)
        super::check_blow_up("abrade", out, &e, &s, &prov)?;
        e.record_series();
        let unmet = Stop { steps: None, ..stop };
        let t_now = e.sys.time - t_start + half_dt;
        if asked && !unmet.reached(done(&e), t_now, e.n_detached, e.sys.abraded(e.n_detached)) {
            let (cap, raise) = match capped {
                true => (format!("the step cap abrade.steps = {}", s.abrade.steps), "raise abrade.steps"),
                false => (format!("--steps {}", stop.steps.unwrap_or(0)), "give more --steps"),
            };
            crate::say!(
                "warning: abrade: stopped at {cap} before {}; continue from {} or {raise}",
                stop.unmet(t_now, e.n_detached, e.sys.abraded(e.n_detached)),
                out.display()
            );
        }
        // saved first: the report is the last thing a stage does, after its output exists
        e.sys.compact_calm = Some(0);
        save(out, &e, &s, prov)?;
        live.finish(&e.sys)?;
        ck.remove();
        // the whole command's steps and changes, resumed or not; the rate is this process's
        crate::say!(
            "abrade: {} steps to abrasion time {:.1} (tool travel {:.2}, {:.2} in all); detached {} (+{}; {} by the abrasion), broken joints {} (+{}); {} -> {}",
            done(&e),
            e.sys.abrasion_time(),
            (e.sys.time - t0) * s.abrade.velocity,
            e.sys.walls.tool_x,
            e.n_detached,
            e.n_detached - d0,
            e.sys.abraded(e.n_detached),
            e.n_broken,
            e.n_broken - b0,
            super::run_rate(particle_steps, wall, e.sys.step - run_from, resumed),
            out.display()
        );
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::Stop;

    #[test]
    fn the_first_condition_met_stops_unless_all_are_asked() {
        let s = Stop {
            until_detached: Some(338),
            until_abraded: Some(168),
            ..Default::default()
        };
        // (steps done, abrasion time, N_d, N_d − N_d0)
        assert!(!s.reached(10, 1.0, 337, 167));
        assert!(s.reached(10, 1.0, 338, 100), "N_d alone");
        assert!(s.reached(10, 1.0, 200, 168), "N_d − N_d0 alone");
        let all = Stop { all: true, ..s };
        assert!(!all.reached(10, 1.0, 338, 167) && !all.reached(10, 1.0, 300, 168));
        assert!(all.reached(10, 1.0, 338, 168));
        let capped = Stop { steps: Some(10), ..all };
        assert!(capped.reached(10, 1.0, 0, 0), "--steps caps an --until-all run");
        let time = Stop {
            until_time: Some(5.0),
            until_abraded: Some(3),
            all: true,
            ..Default::default()
        };
        assert!(!time.reached(0, 5.0, 9, 2) && time.reached(0, 5.0, 9, 3));
        assert!(
            !Stop::default().reached(1_000_000, 1e9, 1_000_000, 1_000_000),
            "nothing asked: never"
        );
    }

    #[test]
    fn a_capped_run_names_only_the_targets_it_missed() {
        let s = Stop {
            until_time: Some(310.0),
            until_detached: Some(1000),
            ..Default::default()
        };
        // the first target reached would have stopped it: all are missed
        assert_eq!(s.unmet(320.0, 5, 0), "abrasion time 310 or N_d = 1000");
        let all = Stop { all: true, ..s };
        assert_eq!(all.unmet(320.0, 5, 0), "N_d = 1000");
        assert_eq!(all.unmet(300.0, 5, 0), "abrasion time 310 and N_d = 1000");
    }
}
