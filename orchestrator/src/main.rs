//! `orchestrator`: run, compare, info, monitor. Argument parsing only; see the library.

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};
use orchestrator::app::{self, ControllerMode, Network};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    version,
    about = "Co-simulation master: an FMI 2.0 CS FMU and a Zenoh controller in lockstep"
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
    /// Zenoh endpoint to listen on (repeatable)
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable)
    #[arg(long)]
    connect: Vec<String>,
    /// a Zenoh JSON5 config that overrides the endpoint options
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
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
    #[command(flatten)]
    net: Net,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario
    Run {
        #[command(flatten)]
        args: RunArgs,
        /// override the scenario's controller.policy (fixed or soft-grasp)
        #[arg(long)]
        policy: Option<String>,
    },
    /// Run fixed stiffness against soft-grasp and write them side by side
    Compare {
        #[command(flatten)]
        args: RunArgs,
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
    /// List an FMU's variables
    Info { fmu: PathBuf },
    /// Print a line per stiffness sample of a run
    Monitor {
        #[command(flatten)]
        net: Net,
        /// stop after this many samples
        #[arg(long)]
        count: Option<u64>,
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
        listen: n.listen,
        connect: n.connect,
        zenoh_config: n.zenoh_config,
    }
}

fn main() -> Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    match Cli::parse().command {
        Command::Run { args, policy } => {
            let out = app::run(
                &args.scenario,
                mode(args.controller),
                policy.as_deref(),
                &network(args.net),
                args.out.as_deref(),
                !args.no_plots,
            )?;
            eprintln!("results in {}", out.display());
        }
        Command::Compare { args } => {
            let out = app::compare(
                &args.scenario,
                mode(args.controller),
                &network(args.net),
                args.out.as_deref(),
                !args.no_plots,
            )?;
            eprintln!("results in {}", out.display());
        }
        Command::Bench { scenario, out, rounds } => {
            print!("{}", orchestrator::bench::run(&scenario, &out, rounds)?);
        }
        Command::Info { fmu } => {
            for (name, vr, kind, causality, description) in orchestrator::fmu::describe(&fmu)? {
                println!("{vr:>4}  {causality:<10} {kind:<8} {name:<20} {description}");
            }
        }
        Command::Monitor { net, count } => orchestrator::monitor::run(&network(net), count)?,
    }
    Ok(())
}
