//! Planar spatial algebra (Featherstone, "Rigid Body Dynamics Algorithms", ch. 2, reduced to the
//! plane). Every vector is expressed in the inertial frame at the inertial origin, so composite
//! inertias add without coordinate transforms.

use std::ops::{Add, AddAssign, Mul, Sub};

/// Planar motion vector: angular rate and the velocity of the body point at the origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// rad/s (or rad/s^2)
    pub w: f64,
    /// m/s (or m/s^2)
    pub vx: f64,
    /// m/s (or m/s^2)
    pub vy: f64,
}

/// Planar force vector: moment about the origin and the force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// N m
    pub n: f64,
    /// N
    pub fx: f64,
    /// N
    pub fy: f64,
}

/// Planar spatial inertia about the origin, stored by its independent entries:
/// `[[J + m|c|^2, -m c_y, m c_x], [-m c_y, m, 0], [m c_x, 0, m]]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inertia {
    /// kg
    pub m: f64,
    /// kg m, mass times COM x
    pub mcx: f64,
    /// kg m, mass times COM y
    pub mcy: f64,
    /// kg m^2, rotational inertia about the origin
    pub jo: f64,
}

impl Motion {
    pub const fn new(w: f64, vx: f64, vy: f64) -> Self {
        Self { w, vx, vy }
    }

    /// Unit rotation about the point `p`.
    pub fn revolute_axis(p: [f64; 2]) -> Self {
        Self {
            w: 1.0,
            vx: p[1],
            vy: -p[0],
        }
    }

    /// Velocity of the body point `p` (linear part of the motion shifted to `p`).
    pub fn point_velocity(self, p: [f64; 2]) -> [f64; 2] {
        [self.vx - self.w * p[1], self.vy + self.w * p[0]]
    }

    /// `self x m`, the motion cross product.
    pub fn cross_motion(self, m: Motion) -> Motion {
        Motion {
            w: 0.0,
            vx: m.w * self.vy - self.w * m.vy,
            vy: self.w * m.vx - m.w * self.vx,
        }
    }

    /// `self x* f`, the force cross product.
    pub fn cross_force(self, f: Force) -> Force {
        Force {
            n: self.vx * f.fy - self.vy * f.fx,
            fx: -self.w * f.fy,
            fy: self.w * f.fx,
        }
    }

    /// Power pairing `m . f`.
    pub fn dot(self, f: Force) -> f64 {
        self.w * f.n + self.vx * f.fx + self.vy * f.fy
    }
}

impl Force {
    /// The force `f` applied at the point `p`.
    pub fn at_point(p: [f64; 2], f: [f64; 2]) -> Self {
        Self {
            n: p[0] * f[1] - p[1] * f[0],
            fx: f[0],
            fy: f[1],
        }
    }
}

impl Inertia {
    /// A body of mass `m` and inertia `j` (about its COM) with its COM at `c`.
    pub fn body(m: f64, j: f64, c: [f64; 2]) -> Self {
        Self {
            m,
            mcx: m * c[0],
            mcy: m * c[1],
            jo: j + m * (c[0] * c[0] + c[1] * c[1]),
        }
    }
}

impl Mul<Motion> for Inertia {
    type Output = Force;
    fn mul(self, v: Motion) -> Force {
        Force {
            n: self.jo * v.w - self.mcy * v.vx + self.mcx * v.vy,
            fx: -self.mcy * v.w + self.m * v.vx,
            fy: self.mcx * v.w + self.m * v.vy,
        }
    }
}

impl Add for Inertia {
    type Output = Inertia;
    fn add(self, o: Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            mcx: self.mcx + o.mcx,
            mcy: self.mcy + o.mcy,
            jo: self.jo + o.jo,
        }
    }
}

impl Add for Motion {
    type Output = Motion;
    fn add(self, o: Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            vx: self.vx + o.vx,
            vy: self.vy + o.vy,
        }
    }
}

impl Mul<f64> for Motion {
    type Output = Motion;
    fn mul(self, s: f64) -> Motion {
        Motion {
            w: self.w * s,
            vx: self.vx * s,
            vy: self.vy * s,
        }
    }
}

impl Add for Force {
    type Output = Force;
    fn add(self, o: Force) -> Force {
        Force {
            n: self.n + o.n,
            fx: self.fx + o.fx,
            fy: self.fy + o.fy,
        }
    }
}

impl AddAssign for Force {
    fn add_assign(&mut self, o: Force) {
        *self = *self + o;
    }
}

impl Sub for Force {
    type Output = Force;
    fn sub(self, o: Force) -> Force {
        Force {
            n: self.n - o.n,
            fx: self.fx - o.fx,
            fy: self.fy - o.fy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinetic_energy_matches_point_mass_formula() {
        let (m, j, c) = (3.0, 0.7, [0.4, -1.3]);
        let v = Motion::new(0.9, -0.2, 1.1);
        let vc = v.point_velocity(c);
        let expected = 0.5 * m * (vc[0] * vc[0] + vc[1] * vc[1]) + 0.5 * j * v.w * v.w;
        let energy = 0.5 * v.dot(Inertia::body(m, j, c) * v);
        assert!((energy - expected).abs() < 1e-14);
    }

    #[test]
    fn cross_products_are_dual() {
        // (v x m) . f = -m . (v x* f)
        let v = Motion::new(0.3, 1.2, -0.7);
        let m = Motion::new(-1.1, 0.4, 2.0);
        let f = Force {
            n: 0.5,
            fx: -0.9,
            fy: 1.7,
        };
        let lhs = v.cross_motion(m).dot(f);
        let rhs = -m.dot(v.cross_force(f));
        assert!((lhs - rhs).abs() < 1e-14);
    }
}
