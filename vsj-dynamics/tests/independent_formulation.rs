//! The production dynamics (CRBA + RNEA in planar spatial algebra) against an independent
//! Lagrangian formulation written here from scratch: explicit COM Jacobians give
//! `M = sum m Jv^T Jv + J Jw^T Jw`, their analytic derivatives give dM/dx, and the Coriolis /
//! centrifugal terms come from the Christoffel symbols of the first kind.

// Index loops read as the formulas they implement (M[a][b], Gamma_abd).
#![allow(clippy::needless_range_loop)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vsj_dynamics::nalgebra::{Cholesky, Vector2};
use vsj_dynamics::{Drive, Model, Params, StiffnessMode, Workspace};

/// One term `len * u(phi_t)` of a COM position, with the coordinates phi_t depends on.
struct Term {
    len: f64,
    phi: f64,
    /// d phi_t / d x_c for each coordinate c (0 or 1)
    dphi: Vec<f64>,
}

struct Lagrangian {
    nq: usize,
    /// per body: mass, inertia, terms of its COM, d phi_body / d x
    bodies: Vec<(f64, f64, Vec<Term>, Vec<f64>)>,
    tip: Vec<Term>,
}

fn dphi(nq: usize, link: Option<usize>) -> Vec<f64> {
    // phi_0 = theta0; phi_i = theta0 + q1 + ... + qi
    (0..nq)
        .map(|c| match (c, link) {
            (2, _) => 1.0,
            (c, Some(i)) if c >= 3 && c - 3 < i => 1.0,
            _ => 0.0,
        })
        .collect()
}

impl Lagrangian {
    fn new(p: &Params, x: &[f64]) -> Self {
        let n = p.n();
        let nq = n + 3;
        let mut angles = vec![x[2]];
        for i in 0..n {
            angles.push(angles[i] + x[3 + i]);
        }
        let mut bodies = vec![(p.base.m, p.base.j, vec![], dphi(nq, None))];
        let mut chain = vec![Term {
            len: p.base.l0,
            phi: angles[0],
            dphi: dphi(nq, None),
        }];
        for i in 0..n {
            let l = &p.links[i];
            let d = dphi(nq, Some(i + 1));
            let mut terms: Vec<Term> = chain
                .iter()
                .map(|t| Term {
                    len: t.len,
                    phi: t.phi,
                    dphi: t.dphi.clone(),
                })
                .collect();
            terms.push(Term {
                len: l.a,
                phi: angles[i + 1],
                dphi: d.clone(),
            });
            bodies.push((l.m, l.j, terms, d.clone()));
            chain.push(Term {
                len: l.a + l.b,
                phi: angles[i + 1],
                dphi: d,
            });
        }
        Lagrangian {
            nq,
            bodies,
            tip: chain,
        }
    }

    /// Jacobian (2 x nq) of a point `base + sum terms`.
    fn jacobian(&self, terms: &[Term]) -> Vec<[f64; 2]> {
        (0..self.nq)
            .map(|c| {
                let mut col = [
                    if c == 0 { 1.0 } else { 0.0 },
                    if c == 1 { 1.0 } else { 0.0 },
                ];
                for t in terms {
                    col[0] += -t.len * t.phi.sin() * t.dphi[c];
                    col[1] += t.len * t.phi.cos() * t.dphi[c];
                }
                col
            })
            .collect()
    }

    /// d J[:, c] / d x_d.
    fn jacobian_derivative(&self, terms: &[Term], c: usize, d: usize) -> [f64; 2] {
        let mut col = [0.0; 2];
        for t in terms {
            col[0] += -t.len * t.phi.cos() * t.dphi[c] * t.dphi[d];
            col[1] += -t.len * t.phi.sin() * t.dphi[c] * t.dphi[d];
        }
        col
    }

    fn mass_matrix(&self) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; self.nq]; self.nq];
        for (mass, inertia, terms, dphi) in &self.bodies {
            let jv = self.jacobian(terms);
            for a in 0..self.nq {
                for b in 0..self.nq {
                    m[a][b] += mass * (jv[a][0] * jv[b][0] + jv[a][1] * jv[b][1])
                        + inertia * dphi[a] * dphi[b];
                }
            }
        }
        m
    }

    /// dM[a][b] / dx[d]
    fn mass_matrix_derivative(&self) -> Vec<Vec<Vec<f64>>> {
        let nq = self.nq;
        let mut dm = vec![vec![vec![0.0; nq]; nq]; nq];
        for (mass, _, terms, _) in &self.bodies {
            let jv = self.jacobian(terms);
            for a in 0..nq {
                for b in 0..nq {
                    for d in 0..nq {
                        let da = self.jacobian_derivative(terms, a, d);
                        let db = self.jacobian_derivative(terms, b, d);
                        dm[a][b][d] += mass
                            * (da[0] * jv[b][0]
                                + da[1] * jv[b][1]
                                + jv[a][0] * db[0]
                                + jv[a][1] * db[1]);
                    }
                }
            }
        }
        dm
    }

    /// c_a = sum_{b,d} Gamma_{abd} xd_b xd_d with the Christoffel symbols of the first kind.
    fn coriolis(&self, xd: &[f64]) -> Vec<f64> {
        let dm = self.mass_matrix_derivative();
        (0..self.nq)
            .map(|a| {
                let mut s = 0.0;
                for b in 0..self.nq {
                    for d in 0..self.nq {
                        let gamma = 0.5 * (dm[a][b][d] + dm[a][d][b] - dm[b][d][a]);
                        s += gamma * xd[b] * xd[d];
                    }
                }
                s
            })
            .collect()
    }
}

fn gauss_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..n {
            let f = a[r][col] / a[col][col];
            for c in col..n {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

fn random_params(rng: &mut ChaCha8Rng, n: usize) -> Params {
    let mut p = Params::reference(n);
    p.base.m = rng.random_range(50.0..200.0);
    p.base.j = rng.random_range(5.0..30.0);
    p.base.l0 = rng.random_range(0.2..1.0);
    for l in &mut p.links {
        l.m = rng.random_range(2.0..20.0);
        l.j = rng.random_range(0.1..2.0);
        l.a = rng.random_range(0.1..1.0);
        l.b = rng.random_range(0.1..1.0);
    }
    p
}

#[test]
fn accelerations_agree_with_euler_lagrange_at_random_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for trial in 0..200 {
        let n = 1 + trial % 4;
        let mut params = random_params(&mut rng, n);
        params.stiffness_mode = StiffnessMode::Direct;
        let model = Model::new(&params).unwrap();
        let lay = model.layout;
        let nq = lay.nq();
        let mut y: Vec<f64> = (0..lay.dim())
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        for i in 0..n {
            y[lay.theta_d(i)] = params.joints[i].n * (y[lay.q(i)] + rng.random_range(-0.05..0.05));
        }
        let mut drive = Drive::idle(n, 0.0);
        drive.k_direct = (0..n).map(|_| rng.random_range(500.0..3000.0)).collect();
        drive.tip_force =
            Vector2::new(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
        drive.tau_base = rng.random_range(-5.0..5.0);
        let mut ws = Workspace::new(&model);
        let mut dy = vec![0.0; lay.dim()];
        model.derivatives(&mut ws, &y, &drive, &mut dy);

        let x = &y[lay.pos()];
        let xd = &y[lay.vel()];
        let lagrangian = Lagrangian::new(&params, x);
        let m = lagrangian.mass_matrix();
        let c = lagrangian.coriolis(xd);
        let jt = lagrangian.jacobian(&lagrangian.tip);
        let mut rhs: Vec<f64> = (0..nq)
            .map(|a| jt[a][0] * drive.tip_force[0] + jt[a][1] * drive.tip_force[1] - c[a])
            .collect();
        rhs[2] += drive.tau_base;
        for i in 0..n {
            let s = y[lay.q(i)] - y[lay.theta_d(i)] / params.joints[i].n;
            rhs[3 + i] -= drive.k_direct[i] * s;
        }
        let xdd = gauss_solve(m.clone(), rhs);
        let scale = xdd.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        for a in 0..nq {
            let got = dy[lay.vel()][a];
            assert!(
                (got - xdd[a]).abs() <= 1e-9 * scale,
                "trial {trial} (n = {n}) coordinate {a}: CRBA/RNEA {got} vs Euler-Lagrange {}",
                xdd[a]
            );
        }

        // The production mass matrix too, entry by entry.
        vsj_dynamics::kinematics::forward_kinematics(&model, x, &mut ws);
        vsj_dynamics::crba::crba(&model, &mut ws);
        for a in 0..nq {
            for b in 0..nq {
                let diff = (ws.mass_matrix[(a, b)] - m[a][b]).abs();
                assert!(diff <= 1e-9 * m[a][a].abs().max(1.0), "M[{a}][{b}]");
            }
        }

        // Momentum and kinetic energy from the explicit Jacobians.
        let (mut px, mut py, mut kinetic) = (0.0, 0.0, 0.0);
        for (mass, inertia, terms, dphi) in &lagrangian.bodies {
            let jv = lagrangian.jacobian(terms);
            let v: [f64; 2] = [
                (0..nq).map(|c| jv[c][0] * xd[c]).sum(),
                (0..nq).map(|c| jv[c][1] * xd[c]).sum(),
            ];
            let w: f64 = (0..nq).map(|c| dphi[c] * xd[c]).sum();
            px += mass * v[0];
            py += mass * v[1];
            kinetic += 0.5 * mass * (v[0] * v[0] + v[1] * v[1]) + 0.5 * inertia * w * w;
        }
        let p = model.momentum(&mut ws, &y);
        assert!((p.px - px).abs() < 1e-9 * px.abs().max(1.0));
        assert!((p.py - py).abs() < 1e-9 * py.abs().max(1.0));
        let mut rotors_and_springs = 0.0;
        for i in 0..n {
            let (jd, jr) = (params.joints[i].jd, params.joints[i].jr);
            let s = y[lay.q(i)] - y[lay.theta_d(i)] / params.joints[i].n;
            rotors_and_springs += 0.5 * jd * y[lay.theta_d_dot(i)].powi(2)
                + 0.5 * jr * y[lay.theta_r_dot(i)].powi(2)
                + 0.5 * drive.k_direct[i] * s * s;
        }
        let e = model.energy(&mut ws, &y, &drive);
        assert!((e - kinetic - rotors_and_springs).abs() < 1e-9 * e.abs().max(1.0));
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for trial in 0..1000 {
        let n = 1 + trial % 5;
        let params = random_params(&mut rng, n);
        let model = Model::new(&params).unwrap();
        let nq = n + 3;
        let x: Vec<f64> = (0..nq).map(|_| rng.random_range(-10.0..10.0)).collect();
        let mut ws = Workspace::new(&model);
        vsj_dynamics::kinematics::forward_kinematics(&model, &x, &mut ws);
        vsj_dynamics::crba::crba(&model, &mut ws);
        let m = ws.mass_matrix.clone();
        for a in 0..nq {
            for b in 0..nq {
                assert_eq!(m[(a, b)], m[(b, a)], "symmetry at ({a}, {b})");
            }
        }
        // Positive definite: v^T M v > 0 for random v, and Cholesky succeeds.
        for _ in 0..5 {
            let v: Vec<f64> = (0..nq).map(|_| rng.random_range(-1.0..1.0)).collect();
            let q: f64 = (0..nq)
                .map(|a| (0..nq).map(|b| v[a] * m[(a, b)] * v[b]).sum::<f64>())
                .sum();
            assert!(q > 0.0);
        }
        assert!(Cholesky::new(m).is_some(), "trial {trial}");
    }
}
