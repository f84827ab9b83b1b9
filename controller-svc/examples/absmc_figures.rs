//! ABSMC figures (the paper's section V.B, fig. 9): the adjustment motor of the reference joint (J_r = 0.106,
//! phi_r = 0.5) under ABSMC with the paper's gains and J^, phi^ at 80 %, a deflection signal driving tau_R, and
//! the reference sweep of [`controller::simulation::sweep_target`]. Prints max |error|, final |error| and
//! max |torque| for sgn (Phi = 0) and sat (Phi > 0), at the 10 ms co-simulation step and at 1 ms.
//!
//! Run: `cargo run --release -p controller-svc --example absmc_figures`

use controller::absmc::{Absmc, AbsmcConfig};
use controller::simulation::{sweep_deflection, sweep_target, AdjustMotorRig, SWEEP_DURATION_S};
use vsj_dynamics::{Params, StiffnessMap};

fn main() -> anyhow::Result<()> {
    let params = Params::default();
    let map = StiffnessMap::new(&params.vsj);
    let top = map.theta_r_max();
    println!(
        "sweep over {SWEEP_DURATION_S} s: steps to 0.25, 0.75, 1, 0, 0.5 theta_r_max (= {top:.2} rad) every 3 s, \
         a 0.25 Hz sinusoid, a final hold; s(t) = 0.05 + 0.03 sin(4 pi t) rad; plant RK4 at dt/10"
    );
    println!(
        "{:<22} {:>8} {:>14} {:>16} {:>16} {:>11}",
        "law", "dt (ms)", "max |e| (rad)", "final |e| (rad)", "max |tau| (N m)", "final rho^"
    );
    for (phi, dt) in [(0.0, 0.001), (0.0, 0.01), (0.5, 0.01), (0.5, 0.001)] {
        let name = if phi == 0.0 {
            "sgn (Phi = 0)".to_string()
        } else {
            format!("sat (Phi = {phi} rad/s)")
        };
        let rig = AdjustMotorRig {
            joint: &params.joints[0],
            map: &map,
            control_dt: dt,
            substeps: 10,
        };
        let mut absmc = Absmc::new(AbsmcConfig {
            boundary_layer: phi,
            ..AbsmcConfig::default()
        })?;
        let record = rig.run(
            &mut absmc,
            0.0,
            SWEEP_DURATION_S,
            &|t| sweep_target(top, t),
            &sweep_deflection,
        )?;
        let max_e = record.error.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let final_e = record.error.last().map_or(0.0, |e| e.abs());
        let max_tau = record.torque.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        println!(
            "{name:<22} {:>8} {max_e:>14.3e} {final_e:>16.3e} {max_tau:>16.3} {:>11.3}",
            dt * 1e3,
            absmc.rho_hat()
        );
    }
    Ok(())
}
