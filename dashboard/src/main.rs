//! `vsj-dashboard`: the live dashboard's server. Argument parsing only; see the library.

use anyhow::Result;
use clap::Parser;
use dashboard::{store::Limits, Options};
use std::net::SocketAddr;

#[derive(Parser)]
#[command(
    version,
    about = "Live dashboard in the browser: every run's manipulator, stiffness and base rate, from Zenoh"
)]
struct Cli {
    /// HTTP address to serve the page on (port 0: any free port; the URL is printed)
    #[arg(long, default_value = "127.0.0.1:8080")]
    http: SocketAddr,
    /// allow an --http address that is not loopback: whoever reaches it sees every run
    #[arg(long)]
    allow_remote: bool,
    /// the Zenoh endpoints (default: connect to tcp/127.0.0.1:7447 when none is given), or a
    /// config file such as certs/zenoh-secure-dashboard.json5
    #[command(flatten)]
    zenoh: vsj_zenoh::ZenohArgs,
    /// runs held at once (past it, the least recently active idle run is dropped)
    #[arg(long, default_value_t = 64)]
    max_runs: usize,
    /// samples of each kind held per case (past it, the oldest are dropped)
    #[arg(long, default_value_t = 30_000)]
    max_samples: usize,
    /// browsers connected at once
    #[arg(long, default_value_t = 32)]
    max_clients: usize,
    /// messages queued per browser before it is dropped as too slow
    #[arg(long, default_value_t = 4096)]
    client_queue: usize,
    /// stop when standard input reaches its end (so that a parent's death, even by SIGKILL, stops
    /// the dashboard it started: `orchestrator --dashboard` holds the other end)
    #[arg(long)]
    stop_with_stdin: bool,
}

fn main() -> Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    dashboard::serve(Options {
        http: cli.http,
        allow_remote: cli.allow_remote,
        zenoh: cli.zenoh,
        limits: Limits {
            max_runs: cli.max_runs,
            max_samples: cli.max_samples,
        },
        max_clients: cli.max_clients,
        client_queue: cli.client_queue,
        ingest_queue: 65_536,
        stop_with_stdin: cli.stop_with_stdin,
    })
}
