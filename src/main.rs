//! The `ssdem` command line: parses and dispatches to [`ssdem::stages`].

use clap::{Args, Parser, Subcommand};
use ssdem::stages::{self, abrade::Stop, Common};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "ssdem",
    version,
    about = "Sub-surface damage of polished fused silica by bonded-sphere DEM (Iordanoff et al. 2008)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Args, Clone, Default)]
struct CommonArgs {
    /// Partial scene document(s) merged in order into the input's scene (generate: into the defaults)
    #[arg(value_name = "FILE", long)]
    config: Vec<PathBuf>,
    /// KEY=VALUE (dotted key, JSON value), applied after --config
    #[arg(value_name = "KEY=VALUE", long)]
    set: Vec<String>,
    /// Worker threads (0, the default: all cores); results do not depend on it
    #[arg(long, value_name = "N", default_value_t = 0, hide_default_value = true, value_parser = thread_count)]
    threads: usize,
    /// No progress bars or notes (the closing report, warnings and errors are still printed)
    #[arg(long)]
    quiet: bool,
    /// Overwrite an existing output; a stepping stage also runs a time step beyond the stability limit
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    ck: CheckpointArgs,
}

/// The checkpoint options, of the stages and of `run`.
#[derive(Args, Clone, Default)]
struct CheckpointArgs {
    /// Continue from the checkpoint (OUT.ckpt.h5) of an interrupted stepping stage, if there is one (`run` always does; other commands write no checkpoint and warn that it has no effect)
    #[arg(long)]
    resume: bool,
    /// Steps between checkpoints of a stepping stage (default: every 5 minutes of wall time; 0: none but the one SIGINT or SIGTERM writes; no effect on other commands)
    #[arg(long, value_name = "STEPS")]
    checkpoint_every: Option<u64>,
}

/// The common options of FORMAT.md for a command without a scene (inspect, export, bench,
/// accuracy, stability): every command takes them, and ignores those it has no use for.
#[derive(Args, Clone, Default)]
struct BasicArgs {
    /// Worker threads (0, the default: all cores; no effect where the command does not step)
    #[arg(long, value_name = "N", default_value_t = 0, hide_default_value = true, value_parser = thread_count)]
    threads: usize,
    /// No progress bars or notes (the closing report, warnings and errors are still printed)
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    ck: IgnoredCheckpointArgs,
}

/// The checkpoint options, accepted (FORMAT.md: every command takes them) but left out of the
/// help of the commands that write no checkpoint.
#[derive(Args, Clone, Default)]
struct IgnoredCheckpointArgs {
    /// Has no effect here (this command writes no checkpoint)
    #[arg(long, hide = true)]
    resume: bool,
    /// Has no effect here (this command writes no checkpoint)
    #[arg(long, value_name = "STEPS", hide = true)]
    checkpoint_every: Option<u64>,
}

/// Options of the stepping stages (sinter, compact, abrade).
#[derive(Args, Clone, Default)]
struct StepArgs {
    /// Record a trajectory frame every this many steps (same as --set output.frame_every=N; 0: none)
    #[arg(value_name = "N", long)]
    frame_every: Option<u64>,
    /// Also stream the trajectory to this MCAP file while running (Foxglove)
    #[arg(value_name = "OUT.mcap", long)]
    mcap: Option<PathBuf>,
}

/// Options of the measurement commands (accuracy, stability).
#[derive(Args, Clone)]
struct StudyArgs {
    /// Output CSV
    #[arg(value_name = "OUT", short = 'o', long = "output")]
    out: PathBuf,
    /// Overwrite an existing output
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    b: BasicArgs,
}

/// Options of every export.
#[derive(Args, Clone, Default)]
struct ExportArgs {
    /// Overwrite an existing output
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    b: BasicArgs,
}

/// What `export` writes.
#[derive(Subcommand)]
enum ExportCmd {
    /// MCAP for Foxglove: point clouds, grains, walls, joint breaks, time series
    Mcap {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        /// Output MCAP file
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        #[command(flatten)]
        o: ExportArgs,
    },
    /// XDMF beside the snapshot (IN.xdmf), for ParaView
    Xdmf {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        #[command(flatten)]
        o: ExportArgs,
    },
    /// A LAMMPS data file (atom_style bpm/sphere, intact joints as bonds), and beside it OUT.scene.json, the scene to import it back with (--config)
    Lammps {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        /// Output data file
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        #[command(flatten)]
        o: ExportArgs,
    },
}

/// What `import` reads.
#[derive(Subcommand)]
enum ImportCmd {
    /// A LAMMPS data file (atom_style sphere or bpm/sphere; types 1 silica, 2 tool, 3 layer, 4 abrasive)
    Lammps {
        /// LAMMPS data file (plain or gzipped)
        data: PathBuf,
        /// Output snapshot
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        #[command(flatten)]
        c: CommonArgs,
    },
}

#[derive(Subcommand)]
enum Cmd {
    /// Random loose spheres in the periodic box (§2.5, Fig. 4a)
    Generate {
        /// Output snapshot
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        #[command(flatten)]
        c: CommonArgs,
    },
    /// Compress to the target packing and bond every contact (Fig. 4b)
    Sinter {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        /// Output snapshot
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        #[command(flatten)]
        c: CommonArgs,
        #[command(flatten)]
        st: StepArgs,
    },
    /// Insert tool and grains, compact under the pressure until at rest (Fig. 4c-d)
    Compact {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        /// Output snapshot
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        #[command(flatten)]
        c: CommonArgs,
        #[command(flatten)]
        st: StepArgs,
    },
    /// Move the tool under the pressure: joints break, particles detach (§3)
    Abrade {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        /// Output snapshot
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        /// Number of steps (with --until-all: the most steps). Without it, a run stops at the
        /// scene's abrade.steps (default 300,000), --until-* or not, warning of a target unmet
        #[arg(value_name = "N", long)]
        steps: Option<u64>,
        /// Stop at this abrasion time
        #[arg(value_name = "T", long, value_parser = finite_time)]
        until_time: Option<f64>,
        /// Stop when this many particles are detached (N_d)
        #[arg(value_name = "N", long)]
        until_detached: Option<usize>,
        /// Stop when the abrasion itself has detached this many (N_d − N_d0, N_d0: detached
        /// when the tool started)
        #[arg(value_name = "N", long)]
        until_abraded: Option<usize>,
        /// Stop only when every --until-* condition holds (otherwise: at the first one met)
        #[arg(long)]
        until_all: bool,
        /// Abrade a compact output that did not come to rest (refused otherwise: the abrasion
        /// would begin with the body falling onto the grains)
        #[arg(long)]
        unrested: bool,
        #[command(flatten)]
        c: CommonArgs,
        #[command(flatten)]
        st: StepArgs,
    },
    /// Depth profiles, roughness, SSD thickness, decay length (§3.2)
    Analyze {
        /// Input snapshot
        #[arg(value_name = "IN.h5")]
        input: PathBuf,
        /// Output snapshot (the input plus /ssdem/analysis)
        #[arg(value_name = "OUT", short = 'o', long = "output")]
        out: PathBuf,
        /// Also write the summary JSON here
        #[arg(value_name = "SUMMARY.json", long)]
        json: Option<PathBuf>,
        /// Analyze the state where the abrasion first had this many detached particles
        #[arg(value_name = "N", long, conflicts_with_all = ["at_time", "at_abraded"], value_parser = positive_count)]
        at_detached: Option<usize>,
        /// Analyze the state where the abrasion itself had first detached this many
        /// (N_d − N_d0)
        #[arg(value_name = "N", long, conflicts_with = "at_time", value_parser = positive_count)]
        at_abraded: Option<usize>,
        /// Analyze the state where the abrasion time first reached this value
        #[arg(value_name = "T", long, value_parser = finite_time)]
        at_time: Option<f64>,
        #[command(flatten)]
        c: CommonArgs,
    },
    /// Run a pipeline document through its stages, skipping those up to date
    Run {
        /// Pipeline JSON
        #[arg(value_name = "PIPELINE.json")]
        pipeline: PathBuf,
        /// Work directory (default: the pipeline's, or work/NAME)
        #[arg(value_name = "DIR", long)]
        workdir: Option<PathBuf>,
        /// Worker threads for every stage (0, the default: the pipeline's, else all cores)
        #[arg(long, value_name = "N", default_value_t = 0, hide_default_value = true, value_parser = thread_count)]
        threads: usize,
        /// No progress bars or notes (the closing report, warnings and errors are still printed)
        #[arg(long)]
        quiet: bool,
        /// Run only this seed of the pipeline's "seeds" (repeatable)
        #[arg(value_name = "K", long = "seed")]
        seeds: Vec<u64>,
        /// Samples (seeds) run at once, sharing the threads (default 1: one after another)
        #[arg(value_name = "J", long, default_value_t = 1, hide_default_value = true, value_parser = job_count)]
        jobs: usize,
        /// Run stages whose time step exceeds the stability limit (refused without it)
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        ck: CheckpointArgs,
    },
    /// Measure the step loop's speed on the shared benchmark scene or generated blocks
    Bench {
        /// Benchmark scene (text, optionally gzipped, e.g. ../shared/bench/scene8k.txt.gz) or a snapshot
        #[arg(value_name = "FILE", long)]
        scene: Option<PathBuf>,
        /// Also run generated bonded blocks of 1e4, 1e5 and 1e6 spheres, and 1e7 if the memory available holds it
        #[arg(long)]
        scale: bool,
        /// Steps to time (default 5000 for the scene; about 5e7 particle-steps per block)
        #[arg(value_name = "N", long)]
        steps: Option<u64>,
        #[command(flatten)]
        b: BasicArgs,
        /// Time the scene with each physics term switched (damping, adhesion, joint shear, rotation, friction, scheme)
        #[arg(long)]
        terms: bool,
        /// KEY=VALUE (dotted scene key, JSON value) for the laws, the time step, the scheme and the physics switches: the contact.*, joint.* and integration.* keys (e.g. contact.friction=0.3); other keys have no effect here
        #[arg(value_name = "KEY=VALUE", long)]
        set: Vec<String>,
        /// Sphere numbering: "morton" renumbers along a Morton curve first, as `generate` does
        /// (LAMMPS sorts its atoms spatially too); "file" keeps the scene's own numbering
        #[arg(long, default_value = "morton", value_parser = ["morton", "file"])]
        order: String,
        /// How each joint's force reaches its two spheres' sums in a fixed order: "auto" (by the
        /// joint count), "per-joint" (a stored result per joint, faster) or "routed" (less
        /// memory); the results are the same to the bit
        #[arg(long, default_value = "auto", value_parser = ["auto", "per-joint", "routed"])]
        joint_sums: String,
        /// Repeat the scene N × N times in x and y (--tile N) first (11 makes the 8k scene 968,000
        /// spheres with the same structure); the default steps shrink to keep the
        /// particle-steps
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
        tile: u64,
    },
    /// Error against time step and cost on a two-sphere impact and a bonded block
    Accuracy {
        #[command(flatten)]
        o: StudyArgs,
    },
    /// Measure the largest stable time step against damping and radius, for velocity Verlet and symplectic Euler
    Stability {
        #[command(flatten)]
        o: StudyArgs,
    },
    /// Write a snapshot for other tools (Foxglove, ParaView, LAMMPS)
    Export {
        #[command(subcommand)]
        what: ExportCmd,
    },
    /// Read another program's file as a snapshot (LAMMPS data)
    Import {
        #[command(subcommand)]
        what: ImportCmd,
    },
    /// Print a readable summary of a snapshot
    Inspect {
        /// Snapshot
        #[arg(value_name = "FILE.h5")]
        file: PathBuf,
        #[command(flatten)]
        b: BasicArgs,
    },
}

/// The options of a command that takes only some of the common ones.
fn plain(threads: usize, force: bool, quiet: bool) -> Common {
    Common {
        threads,
        force,
        quiet,
        ..Default::default()
    }
}

fn stepping(c: CommonArgs, st: StepArgs) -> Common {
    let mut c = common(c);
    if let Some(n) = st.frame_every {
        c.set.push(format!("output.frame_every={n}"));
    }
    c.mcap = st.mcap;
    c
}

/// The options of a stage that does not step: the checkpoint options are accepted (they are
/// common to every stage, FORMAT.md) but have nothing to act on, which it says.
fn not_stepping(stage: &str, c: CommonArgs) -> Common {
    no_checkpoints(stage, &c.ck);
    common(c)
}

/// Warns that `--resume` and `--checkpoint-every`, given to a command that writes no
/// checkpoint, have no effect.
fn no_checkpoints(cmd: &str, ck: &CheckpointArgs) {
    if ck.resume || ck.checkpoint_every.is_some() {
        ssdem::say!("warning: {cmd}: --resume and --checkpoint-every have no effect (it writes no checkpoint)");
    }
}

/// The options of a command that takes only the basic common ones (and maybe `--force`).
fn basic(cmd: &str, b: &BasicArgs, force: bool) -> Common {
    no_checkpoints(
        cmd,
        &CheckpointArgs {
            resume: b.ck.resume,
            checkpoint_every: b.ck.checkpoint_every,
        },
    );
    plain(b.threads, force, b.quiet)
}

fn common(c: CommonArgs) -> Common {
    Common {
        mcap: None,
        config: c.config,
        set: c.set,
        threads: c.threads,
        quiet: c.quiet,
        force: c.force,
        unstable: c.force,
        // abrade's own flag, set by its arguments
        unrested: false,
        command: shell_words::join(std::env::args()),
        pipeline_key: String::new(),
        resume: c.ck.resume,
        checkpoint_every: c.ck.checkpoint_every,
    }
}

/// An abrasion time given on the command line: finite and at least 0 (`NaN` never stops).
fn finite_time(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .map_err(|e| format!("expected a number: {e}"))
        .and_then(stages::abrasion_time)
}

/// `--threads`: 0 (all cores) up to [`stages::most_threads`].
fn thread_count(s: &str) -> Result<usize, String> {
    s.parse::<usize>()
        .map_err(|e| format!("expected a whole number of threads: {e}"))
        .and_then(stages::thread_count)
}

/// `--jobs`: 1 up to [`stages::most_threads`].
fn job_count(s: &str) -> Result<usize, String> {
    let most = stages::most_threads();
    match s.parse::<usize>() {
        Ok(n) if (1..=most).contains(&n) => Ok(n),
        Ok(_) => Err(format!("expected 1 to {most} samples at once ({})", stages::most_rule())),
        Err(e) => Err(format!("expected a whole number of samples: {e}")),
    }
}

/// A count of detached spheres that marks a state: at least 1, as `output.milestones_*`.
fn positive_count(s: &str) -> Result<usize, String> {
    s.parse::<usize>()
        .map_err(|e| format!("expected a whole number: {e}"))
        .and_then(stages::state_count)
}

fn main() {
    // A write beyond a file-size limit must fail with an error, not kill the process.
    let _ = signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    );
    let cli = Cli::try_parse().unwrap_or_else(|e| command_line_error(e));
    let result = match cli.cmd {
        Cmd::Generate { out, c } => stages::generate::run(&out, &not_stepping("generate", c)),
        Cmd::Sinter { input, out, c, st } => stages::sinter::run(&input, &out, &stepping(c, st)),
        Cmd::Compact { input, out, c, st } => stages::compact::run(&input, &out, &stepping(c, st)),
        Cmd::Abrade {
            input,
            out,
            steps,
            until_time,
            until_detached,
            until_abraded,
            until_all,
            unrested,
            c,
            st,
        } => stages::abrade::run(
            &input,
            &out,
            Stop {
                steps,
                until_time,
                until_detached,
                until_abraded,
                all: until_all,
            },
            &Common {
                unrested,
                ..stepping(c, st)
            },
        ),
        Cmd::Analyze {
            input,
            out,
            json,
            at_detached,
            at_abraded,
            at_time,
            c,
        } => {
            let at = stages::analyze::At::from_args(at_detached, at_abraded, at_time);
            stages::analyze::run(&input, &out, json.as_deref(), at, &not_stepping("analyze", c))
        }
        Cmd::Run {
            pipeline,
            workdir,
            threads,
            quiet,
            seeds,
            jobs,
            force,
            ck,
        } => {
            let c = Common {
                threads,
                quiet,
                unstable: force,
                checkpoint_every: ck.checkpoint_every,
                ..Default::default()
            };
            let opts = stages::run::RunOptions { workdir, seeds, jobs };
            stages::run::run(&pipeline, &opts, &c)
        }
        Cmd::Bench {
            scene,
            scale,
            steps,
            b,
            terms,
            set,
            order,
            joint_sums,
            tile,
        } => {
            let c = basic("bench", &b, false);
            let o = stages::bench::Options {
                scene,
                scale,
                steps,
                terms,
                set,
                morton: order == "morton",
                joint_sums: match joint_sums.as_str() {
                    "per-joint" => Some(ssdem::engine::sums::Mode::PerJoint),
                    "routed" => Some(ssdem::engine::sums::Mode::Routed),
                    _ => None,
                },
                tile: tile as usize,
            };
            stages::bench::run(&o, &c)
        }
        Cmd::Inspect { file, b } => {
            let _ = basic("inspect", &b, false);
            stages::inspect::run(&file)
        }
        Cmd::Accuracy { o } => stages::accuracy::run(&o.out, &basic("accuracy", &o.b, o.force)),
        Cmd::Stability { o } => stages::stability::run(&o.out, &basic("stability", &o.b, o.force)),
        Cmd::Export { what } => match what {
            ExportCmd::Mcap { input, out, o } => stages::export::mcap(&input, &out, &basic("export", &o.b, o.force)),
            ExportCmd::Xdmf { input, o } => stages::export::xdmf(&input, &basic("export", &o.b, o.force)),
            ExportCmd::Lammps { input, out, o } => stages::import::export(&input, &out, &basic("export", &o.b, o.force)),
        },
        Cmd::Import {
            what: ImportCmd::Lammps { data, out, c },
        } => stages::import::lammps(&data, &out, &common(c)),
    };
    if let Err(e) = result {
        // one line, whatever a library's message holds (HDF5's carry newlines)
        let text = format!("{e:#}");
        let line: Vec<&str> = text.split('\n').map(str::trim).filter(|l| !l.is_empty()).collect();
        ssdem::say!("ssdem: error: {}", line.join(" "));
        std::process::exit(1);
    }
}

/// clap's tip for a value that starts with `-`: "to pass '-5' as a value, use '-- -5'".
fn is_dash_dash_tip(line: &str) -> bool {
    line.starts_with("tip: to pass") && line.contains("use '-- ")
}

/// A command line clap cannot take: help and version as clap prints them; any other error
/// as one line (FORMAT.md: a one-line cause on stderr), the cause clap gives and where to
/// look, with clap's exit status for a malformed command line, 2 (bad input files exit 1).
fn command_line_error(e: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    // the cause and what clap adds to it (the missing arguments, the possible values, a
    // tip), joined on one line; the usage and the pointer to --help are left out
    let text = e.render().to_string();
    let cause: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        // clap's "to pass '-5' as a value, use '-- -5'" would make it a positional argument
        .filter(|l| !l.is_empty() && !is_dash_dash_tip(l))
        .collect();
    let negative = text.contains("unexpected argument '-")
        && text
            .split("unexpected argument '-")
            .nth(1)
            .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit() || c == '.'));

    let mut cause = if cause.is_empty() {
        "error: cannot read the command line".to_string()
    } else {
        cause.join(" ")
    };
    if negative {
        cause.push_str(": no ssdem option takes a negative number (a --set value may: --set KEY=-1)");
    }
    ssdem::say!("ssdem: {cause} (ssdem --help, or ssdem COMMAND --help, lists the arguments)");
    std::process::exit(e.exit_code());
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// The commands that run (nested ones by their path, `export mcap`).
    fn leaves(c: &clap::Command, path: &str, out: &mut Vec<(String, clap::Command)>) {
        for sub in c.get_subcommands() {
            let p = format!("{path} {}", sub.get_name()).trim().to_string();
            if sub.has_subcommands() {
                leaves(sub, &p, out);
            } else {
                out.push((p, sub.clone()));
            }
        }
    }

    /// FORMAT.md: `--threads N`, `--quiet`, `--resume` and `--checkpoint-every STEPS` are
    /// common options, so every command takes them.
    #[test]
    fn every_command_takes_the_common_options() {
        Cli::command().debug_assert();
        let mut all = Vec::new();
        leaves(&Cli::command(), "", &mut all);
        assert!(all.len() >= 14, "{}", all.len());
        for (name, cmd) in &all {
            let longs: Vec<&str> = cmd.get_arguments().filter_map(|a| a.get_long()).collect();
            for o in ["threads", "quiet", "resume", "checkpoint-every"] {
                assert!(longs.contains(&o), "ssdem {name} does not take --{o}");
            }
        }
        for args in [
            "ssdem inspect x.h5 --quiet --threads 1",
            "ssdem inspect x.h5 --resume --checkpoint-every 10",
            "ssdem export mcap x.h5 -o x.mcap --threads 1 --quiet",
            "ssdem export xdmf x.h5 --threads 1 --quiet --resume",
            "ssdem export lammps x.h5 -o x.data --threads 1 --checkpoint-every 5",
            "ssdem bench --quiet --threads 1 --resume",
            "ssdem accuracy -o a.csv --threads 1 --quiet --checkpoint-every 5",
            "ssdem analyze a.h5 -o b.h5 --threads 1 --quiet --resume --checkpoint-every 5",
        ] {
            if let Err(e) = Cli::try_parse_from(args.split(' ')) {
                panic!("{args}: {e}");
            }
        }
    }
}
