//! `orchestrator`: run, compare, sweep, info, monitor, dashboard, bench. Argument parsing only; see the library.

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};
use orchestrator::app::{self, ControllerMode, Network};
use orchestrator::{outln, stdout};
use orchestrator::dashboard::Beside;
use std::path::PathBuf;
use std::process::ExitCode;
use vsj_protocol::PolicyKind;
use vsj_zenoh::ZenohArgs;

#[derive(Parser)]
#[command(
    version,
    about = "Co-simulation master: an FMI 2.0 or 3.0 CS FMU and a Zenoh controller in lockstep"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Mode {
    Spawn,
    External,
    None,
}

#[derive(Args)]
struct Net {
    /// run id: the {run} of vsj/{run}/...
    #[arg(long, default_value = "default")]
    run: String,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

#[derive(Args)]
struct RunArgs {
    /// scenario file (TOML)
    scenario: PathBuf,
    /// where the controller comes from
    #[arg(long, value_enum, default_value = "spawn")]
    controller: Mode,
    /// output directory (default results/<scenario>)
    #[arg(long)]
    out: Option<PathBuf>,
    /// skip the PNG plots
    #[arg(long)]
    no_plots: bool,
    /// override the scenario's controller.on_failure: abort or resume
    #[arg(long, value_name = "POLICY")]
    on_failure: Option<orchestrator::scenario::OnFailure>,
    #[command(flatten)]
    net: Net,
    #[command(flatten)]
    dashboard: orchestrator::dashboard::Flags,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario
    Run {
        #[command(flatten)]
        args: RunArgs,
        /// override the scenario's controller.policy (fixed or soft-grasp)
        #[arg(long)]
        policy: Option<PolicyKind>,
    },
    /// Run several policies on one scenario (default: fixed stiffness against soft-grasp) and write
    /// them side by side
    Compare {
        #[command(flatten)]
        args: RunArgs,
        /// the policies, comma-separated, in the order they run
        #[arg(long, value_delimiter = ',', default_value = "fixed,soft-grasp")]
        policies: Vec<PolicyKind>,
    },
    /// Measure the performance figures and write docs/performance.md
    Bench {
        /// scenario file (TOML)
        #[arg(default_value = "scenarios/paper.toml")]
        scenario: PathBuf,
        /// report file
        #[arg(long, default_value = "docs/performance.md")]
        out: PathBuf,
        /// rounds of 10 round trips per transport
        #[arg(long, default_value_t = 200)]
        rounds: usize,
    },
    /// Run a grid or Monte Carlo study over plant parameters and controller-model mismatch,
    /// concurrently over a pool of controllers -> DIR/sweep.{csv,json,png}
    Sweep {
        /// scenario file (TOML)
        scenario: PathBuf,
        /// FMU start value to sweep: NAME=LO:HI:STEP or NAME=v1,v2,... (repeatable)
        #[arg(long = "param", value_name = "NAME=RANGE")]
        params: Vec<String>,
        /// controller-model scale factor to sweep, relative to the plant: base.m, base.J, link.m or
        /// link.J, as NAME=LO:HI:STEP or NAME=v1,v2,... (repeatable)
        #[arg(long, value_name = "NAME=RANGE")]
        mismatch: Vec<String>,
        /// draw N Monte Carlo points uniformly within the ranges instead of the grid
        #[arg(long, value_name = "N")]
        samples: Option<usize>,
        /// seed of the draws (default: the scenario's experiment.seed)
        #[arg(long)]
        seed: Option<u64>,
        /// soft-grasp, fixed or both
        #[arg(long, default_value = "both")]
        policy: String,
        /// concurrent runs, and the size of the spawned controller pool (default: the number of
        /// cores; with --connect: the pool members found through the router)
        #[arg(long)]
        workers: Option<usize>,
        /// with --connect (a Zenoh router) or --zenoh-config: use the controller pool reachable
        /// there and spawn none
        #[command(flatten)]
        zenoh: ZenohArgs,
        /// output directory (default results/<scenario>/sweep)
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Show an FMU's model description: FMI version, interfaces, capabilities, variables
    Info { fmu: PathBuf },
    /// Print a line per stiffness sample of a run
    Monitor {
        #[command(flatten)]
        net: Net,
        /// stop after this many samples
        #[arg(long)]
        count: Option<u64>,
    },
    /// Serve the live dashboard in the browser (runs vsj-dashboard with these arguments; see
    /// `orchestrator dashboard --help`)
    #[command(disable_help_flag = true)]
    Dashboard {
        /// vsj-dashboard's arguments: --http ADDR, --listen/--connect EP, --zenoh-config FILE, ...
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
}

fn mode(m: Mode) -> ControllerMode {
    match m {
        Mode::Spawn => ControllerMode::Spawn,
        Mode::External => ControllerMode::External,
        Mode::None => ControllerMode::None,
    }
}

fn network(n: Net) -> Network {
    Network {
        run: n.run,
        zenoh: n.zenoh,
        dashboard: None,
    }
}

/// Ends quietly and successfully when stdout is closed (`orchestrator info X.fmu | head`); any
/// other error prints as a returned `Result` would.
fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    stdout::quiet_on_closed_stdout();
    match std::panic::catch_unwind(run) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) if stdout::is_closed(&e) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("Error: {e:?}");
            ExitCode::FAILURE
        }
        Err(panic) if stdout::is_closed_panic(&*panic) => ExitCode::SUCCESS,
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

fn run() -> Result<()> {
    match Cli::parse().command {
        Command::Run { args, policy } => {
            let beside = Beside::start(&args.dashboard, !matches!(args.controller, Mode::None))?;
            let out = app::run(
                &args.scenario,
                mode(args.controller),
                policy,
                args.on_failure,
                &beside.feed(network(args.net)),
                args.out.as_deref(),
                !args.no_plots,
            );
            beside.hold(out.as_ref().err());
            eprintln!("results in {}", out?.display());
        }
        Command::Compare { args, policies } => {
            let beside = Beside::start(&args.dashboard, !matches!(args.controller, Mode::None))?;
            let out = app::compare(
                &args.scenario,
                &policies,
                mode(args.controller),
                args.on_failure,
                &beside.feed(network(args.net)),
                args.out.as_deref(),
                !args.no_plots,
            );
            beside.hold(out.as_ref().err());
            eprintln!("results in {}", out?.display());
        }
        Command::Bench {
            scenario,
            out,
            rounds,
        } => {
            stdout::write(&orchestrator::bench::run(&scenario, &out, rounds)?)?;
        }
        Command::Sweep {
            scenario,
            params,
            mismatch,
            samples,
            seed,
            policy,
            workers,
            zenoh,
            out,
        } => {
            use orchestrator::sweep::{self, Axis, AxisKind};
            let mut axes = vec![];
            for p in &params {
                axes.push(Axis::parse(p, AxisKind::Plant)?);
            }
            for m in &mismatch {
                axes.push(Axis::parse(m, AxisKind::Mismatch)?);
            }
            let out = out.unwrap_or_else(|| {
                PathBuf::from("results")
                    .join(orchestrator::scenario::Scenario::name(&scenario))
                    .join("sweep")
            });
            let options = sweep::SweepOptions {
                axes,
                samples,
                seed,
                policies: sweep::policies(&policy)?,
                workers,
                net: Network {
                    run: String::new(),
                    zenoh,
                    dashboard: None,
                },
                out: out.clone(),
                show_progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            };
            let outcome = sweep::run(&scenario, &options)?;
            outln!(
                "{}",
                serde_json::to_string_pretty(&outcome.summary["aggregate"])?
            )?;
            eprintln!(
                "{} runs on {} workers in {:.2} s; results in {}",
                outcome.runs.len(),
                outcome.workers,
                outcome.wall_s,
                out.display()
            );
        }
        Command::Info { fmu } => stdout::write(&orchestrator::info::render(
            &orchestrator::fmu::describe(&fmu)?,
        ))?,
        Command::Monitor { net, count } => orchestrator::monitor::run(&network(net), count)?,
        Command::Dashboard { args } => orchestrator::dashboard::exec(&args)?,
    }
    Ok(())
}
