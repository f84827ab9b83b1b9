//! `orchestrator monitor`: a live line per stiffness sample of a run.

use crate::app::Network;
use anyhow::{anyhow, Result};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, StiffnessSample};
use zenoh::Wait;

/// Prints a line per stiffness sample published on `vsj/{run}/stiffness`, connecting to
/// `tcp/127.0.0.1:7447` when no endpoint is given, until `count` samples have arrived (an
/// undecodable one counts, reported on stderr), or forever.
pub fn run(net: &Network, count: Option<u64>) -> Result<()> {
    let mut zenoh = net.zenoh.clone();
    if zenoh.connect.is_empty() && zenoh.listen.is_empty() {
        zenoh.connect = vec!["tcp/127.0.0.1:7447".to_string()];
    }
    let session = vsj_zenoh::open(zenoh.config()?)?;
    let key = keys::stiffness(&net.run);
    let subscriber = session
        .declare_subscriber(&key)
        .wait()
        .map_err(|e| anyhow!("subscribing to {key}: {e}"))?;
    eprintln!("listening on {key}");
    let mut seen = 0;
    while count.is_none_or(|c| seen < c) {
        let sample = subscriber
            .recv()
            .map_err(|e| anyhow!("subscription ended: {e}"))?;
        let encoding = Encoding::from_mime(&sample.encoding().to_string());
        match codec::decode::<StiffnessSample>(&sample.payload().to_bytes(), encoding) {
            Ok(s) => crate::outln!(
                "seq {:>5}  t {:>8.3}  k {:?}  k_desired {:?}",
                s.seq,
                s.t,
                s.k_actual,
                s.k_desired
            )?,
            Err(e) => eprintln!("undecodable sample on {key}: {e}"),
        }
        seen += 1;
    }
    Ok(())
}
