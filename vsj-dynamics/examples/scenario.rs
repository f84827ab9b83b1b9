//! Runs the paper's scenario on the bare plant (no controller) and prints cost and drift.
//! `cargo run --release -p vsj-dynamics --example scenario -- [rtol] [max_step] [mode]`
use std::time::Instant;
use vsj_dynamics::{Params, Plant, StiffnessMode};

fn run(params: &Params) -> (Vec<vsj_dynamics::Outputs>, f64, u64) {
    let mut plant = Plant::new(params.clone(), 0.0).unwrap();
    let mut out = vec![plant.outputs()];
    let start = Instant::now();
    for k in 0..500 {
        plant.advance(0.01).unwrap();
        let _ = k;
        out.push(plant.outputs());
    }
    (
        out,
        start.elapsed().as_secs_f64(),
        plant.stats().evaluations,
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut params = Params::default();
    if let Some(r) = args.get(1) {
        params.solver.rtol = r.parse().unwrap();
    }
    if let Some(h) = args.get(2) {
        params.solver.max_step = h.parse().unwrap();
    }
    if let Some(a) = args.get(4) {
        params.solver.atol = a.parse().unwrap();
    }
    if args.get(3).map(|s| s == "direct").unwrap_or(false) {
        params.stiffness_mode = StiffnessMode::Direct;
    }
    let mut tight = params.clone();
    tight.solver.rtol = 1e-13;
    tight.solver.atol = 1e-15;
    tight.solver.max_step = 1e-3;
    let (reference, _, _) = run(&tight);
    let (out, secs, evals) = run(&params);
    type Signal = Box<dyn Fn(&vsj_dynamics::Outputs) -> f64>;
    let signals: Vec<(&str, Signal)> = vec![
        ("base.omega", Box::new(|o| o.base_omega)),
        ("base.theta", Box::new(|o| o.base_theta)),
        ("qd1", Box::new(|o| o.qd[0])),
        ("qd2", Box::new(|o| o.qd[1])),
        ("theta_d_dot1", Box::new(|o| o.theta_d_dot[0])),
        ("theta_r1", Box::new(|o| o.theta_r[0])),
        ("k1", Box::new(|o| o.k[0])),
        ("tau_R1", Box::new(|o| o.tau_R[0])),
        ("deflection2", Box::new(|o| o.deflection[1])),
        ("deflection1", Box::new(|o| o.deflection[0])),
        ("energy", Box::new(|o| o.energy)),
        ("L", Box::new(|o| o.momentum_l)),
        ("ee.vx", Box::new(|o| o.ee_vx)),
    ];
    let mut worst: f64 = 0.0;
    for (name, f) in &signals {
        let max = reference.iter().map(|o| f(o).abs()).fold(0.0, f64::max);
        let err = reference
            .iter()
            .zip(&out)
            .map(|(a, b)| (f(a) - f(b)).abs())
            .fold(0.0, f64::max);
        let rel = if max > 0.0 { err / max } else { err };
        worst = worst.max(rel);
        println!("{name:>14}: max {max:.4e} err {err:.3e} rel {rel:.3e}");
    }
    let last = out.last().unwrap();
    println!(
        "P = ({:.12}, {:.12}), L = {:.3e}, E = {:.6}",
        last.momentum_px, last.momentum_py, last.momentum_l, last.energy
    );
    println!(
        "wall {:.3} ms, RTF {:.0}, evals {evals}, ns/eval {:.0}, worst rel {worst:.2e}",
        secs * 1e3,
        5.0 / secs,
        secs * 1e9 / evals as f64
    );
}
