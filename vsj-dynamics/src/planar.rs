//! Planar spatial algebra (Featherstone, "Rigid Body Dynamics Algorithms", ch. 2, reduced to the
//! plane). Every vector is expressed in the inertial frame at the inertial origin, so composite
//! inertias add without coordinate transforms.
//!
//! Points and the linear parts of the spatial vectors are nalgebra's fixed-size [`Point2`] and
//! [`Vector2`]. The three-entry spatial products are written out term by term, in the order of
//! the textbook formulas, rather than as 3 x 3 matrix products: that keeps each product's
//! floating-point evaluation order fixed (and the zero entries of the planar inertia out of it).

use nalgebra::{Point2, Vector2};
use std::ops::{Add, AddAssign, Mul, Sub};

/// A point of the plane in the inertial frame, m.
pub type Point = Point2<f64>;
/// A free planar vector in the inertial frame (a velocity in m/s, a force in N, an offset in m).
pub type Vector = Vector2<f64>;

/// `v` turned by +90 degrees, `(-v_y, v_x)`: in the plane, `w x r = w perp(r)`.
fn perp(v: &Vector) -> Vector {
    Vector::new(-v.y, v.x)
}

/// Planar motion vector: angular rate and the velocity of the body point at the origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular rate, rad/s (or angular acceleration, rad/s^2).
    pub w: f64,
    /// Velocity of the body point at the inertial origin, m/s (or its acceleration, m/s^2).
    pub v: Vector,
}

/// Planar force vector: moment about the origin and the force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the inertial origin, N m.
    pub n: f64,
    /// Force, N.
    pub f: Vector,
}

/// Planar spatial inertia about the origin, stored by its independent entries:
/// `[[J + m|c|^2, -m c_y, m c_x], [-m c_y, m, 0], [m c_x, 0, m]]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inertia {
    /// Mass, kg.
    pub m: f64,
    /// First moment of mass: mass times the COM position, kg m.
    pub mc: Vector,
    /// Rotational inertia about the origin, kg m^2.
    pub jo: f64,
}

impl Motion {
    /// The motion of angular rate `w` (rad/s) whose body point at the origin moves at `(vx, vy)`
    /// (m/s).
    pub fn new(w: f64, vx: f64, vy: f64) -> Self {
        Self {
            w,
            v: Vector::new(vx, vy),
        }
    }

    /// Unit rotation about the point `p` (1 rad/s; the origin's point moves at `-perp(p)` m/s).
    pub fn revolute_axis(p: &Point) -> Self {
        Self {
            w: 1.0,
            v: Vector::new(p.y, -p.x),
        }
    }

    /// Velocity of the body point `p`: the linear part of the motion shifted to `p`, m/s.
    pub fn point_velocity(&self, p: &Point) -> Vector {
        self.v + perp(&p.coords) * self.w
    }

    /// `self x m`, the motion cross product.
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: 0.0,
            v: perp(&m.v) * self.w - perp(&self.v) * m.w,
        }
    }

    /// `self x* f`, the force cross product.
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.v.perp(&f.f),
            f: perp(&f.f) * self.w,
        }
    }

    /// Power pairing `m . f`, W (per unit rate when `self` is an axis).
    pub fn dot(&self, f: &Force) -> f64 {
        self.w * f.n + self.v.x * f.f.x + self.v.y * f.f.y
    }
}

impl Force {
    /// The force `f` (N) applied at the point `p`: its moment about the origin is `p x f`.
    pub fn at_point(p: &Point, f: &Vector) -> Self {
        Self {
            n: p.coords.perp(f),
            f: *f,
        }
    }
}

impl Inertia {
    /// A body of mass `m` (kg) and inertia `j` (kg m^2, about its COM) with its COM at `c`.
    pub fn body(m: f64, j: f64, c: &Point) -> Self {
        Self {
            m,
            mc: c.coords * m,
            jo: j + m * c.coords.norm_squared(),
        }
    }
}

impl Mul<Motion> for Inertia {
    type Output = Force;
    /// The momentum `I v` of a body moving with `v`.
    fn mul(self, v: Motion) -> Force {
        Force {
            n: self.jo * v.w - self.mc.y * v.v.x + self.mc.x * v.v.y,
            f: perp(&self.mc) * v.w + v.v * self.m,
        }
    }
}

impl Add for Inertia {
    type Output = Inertia;
    fn add(self, o: Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            mc: self.mc + o.mc,
            jo: self.jo + o.jo,
        }
    }
}

impl Add for Motion {
    type Output = Motion;
    fn add(self, o: Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
}

impl Mul<f64> for Motion {
    type Output = Motion;
    fn mul(self, s: f64) -> Motion {
        Motion {
            w: self.w * s,
            v: self.v * s,
        }
    }
}

impl Add for Force {
    type Output = Force;
    fn add(self, o: Force) -> Force {
        Force {
            n: self.n + o.n,
            f: self.f + o.f,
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
            f: self.f - o.f,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinetic_energy_matches_point_mass_formula() {
        let (m, j, c) = (3.0, 0.7, Point::new(0.4, -1.3));
        let v = Motion::new(0.9, -0.2, 1.1);
        let vc = v.point_velocity(&c);
        let expected = 0.5 * m * vc.norm_squared() + 0.5 * j * v.w * v.w;
        let energy = 0.5 * v.dot(&(Inertia::body(m, j, &c) * v));
        assert!((energy - expected).abs() < 1e-14);
    }

    #[test]
    fn cross_products_are_dual() {
        // (v x m) . f = -m . (v x* f)
        let v = Motion::new(0.3, 1.2, -0.7);
        let m = Motion::new(-1.1, 0.4, 2.0);
        let f = Force {
            n: 0.5,
            f: Vector::new(-0.9, 1.7),
        };
        let lhs = v.cross_motion(&m).dot(&f);
        let rhs = -m.dot(&v.cross_force(&f));
        assert!((lhs - rhs).abs() < 1e-14);
    }

    #[test]
    fn point_velocity_is_rigid_body_motion() {
        // A rotation about p leaves p at rest; any other point moves at w x (r - p).
        let p = Point::new(0.8, -0.3);
        let axis = Motion::revolute_axis(&p) * 2.5;
        assert_eq!(axis.point_velocity(&p), Vector::zeros());
        let r = Point::new(-0.2, 0.6);
        let expected = perp(&(r - p)) * 2.5;
        assert!((axis.point_velocity(&r) - expected).norm() < 1e-15);
    }
}
