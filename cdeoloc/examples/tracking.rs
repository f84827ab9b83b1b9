//! Online use: how closely warm-started CDEOLOC (one `solve` per step, the crate's default settings, `d = 3`)
//! follows an optimum that moves about 0.01 per step, with and without `reseed_on_cycle`; the same moving sphere as
//! the crate's `warm_start_tracks_a_slowly_moving_optimum` test, over seeds 0..10.
//!
//! `cargo run --release -p cdeoloc --example tracking`

use cdeoloc::{Bounds, Cdeoloc, CdeolocConfig};

fn main() -> Result<(), cdeoloc::Error> {
    let bounds = Bounds::uniform(3, -2.0, 2.0)?;
    println!("distance of each step's answer from the moving optimum, steps 20-199, medians over seeds 0..10");
    for reseed_on_cycle in [false, true] {
        let (mut means, mut worsts) = (Vec::new(), Vec::new());
        for seed in 0..11 {
            let config = CdeolocConfig {
                reseed_on_cycle,
                seed,
                ..CdeolocConfig::default()
            };
            let mut solver = Cdeoloc::new(config, &bounds)?;
            let mut late = Vec::new();
            for step in 0..200 {
                let t = f64::from(step) * 0.01;
                let centre = [t.sin(), (0.5 * t).cos(), 0.3 * t - 0.5];
                let objective = |x: &[f64]| {
                    x.iter()
                        .zip(&centre)
                        .map(|(v, c)| (v - c).powi(2))
                        .sum::<f64>()
                };
                let distance = solver.solve(&objective, &bounds).fitness.sqrt();
                if step >= 20 {
                    late.push(distance);
                }
            }
            means.push(late.iter().sum::<f64>() / late.len() as f64);
            worsts.push(late.iter().copied().fold(0.0, f64::max));
        }
        means.sort_by(f64::total_cmp);
        worsts.sort_by(f64::total_cmp);
        println!(
            "reseed_on_cycle {reseed_on_cycle:<5}: mean distance {:.4}, worst distance {:.4}",
            means[5], worsts[5]
        );
    }
    Ok(())
}
