//! Forward-mode dual numbers with up to eight derivatives: a value and its gradient with
//! respect to one segment's encoded outputs, carried through the tip frame's computation
//! ([`crate::tip_frame`]) so that its derivatives are exact (those of the computed frame, to
//! round-off).

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// The most derivatives a dual number carries: the longest encoding (the spline's 8 outputs).
pub(crate) const DERIVATIVES: usize = 8;

/// A value `v` and its derivatives `d[j] = ∂v/∂yⱼ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Dual {
    pub v: f64,
    pub d: [f64; DERIVATIVES],
}

impl Dual {
    /// A constant (all derivatives 0).
    pub fn constant(v: f64) -> Dual {
        Dual {
            v,
            d: [0.0; DERIVATIVES],
        }
    }

    /// The variable `yⱼ = v` (derivative 1 in slot `j`).
    pub fn variable(v: f64, j: usize) -> Dual {
        let mut d = [0.0; DERIVATIVES];
        d[j] = 1.0;
        Dual { v, d }
    }

    /// `f(self)` given `f(v)` and `f′(v)`: the chain rule.
    #[inline]
    pub fn map(self, value: f64, slope: f64) -> Dual {
        Dual {
            v: value,
            d: self.d.map(|x| x * slope),
        }
    }

    pub fn sqrt(self) -> Dual {
        let s = self.v.sqrt();
        self.map(s, 0.5 / s)
    }

    pub fn exp(self) -> Dual {
        let e = self.v.exp();
        self.map(e, e)
    }

    pub fn sin_cos(self) -> (Dual, Dual) {
        let (s, c) = self.v.sin_cos();
        (self.map(s, c), self.map(c, -s))
    }

    /// `atan2(self, x)`.
    pub fn atan2(self, x: Dual) -> Dual {
        let r2 = self.v * self.v + x.v * x.v;
        let mut d = [0.0; DERIVATIVES];
        for ((o, dy), dx) in d.iter_mut().zip(&self.d).zip(&x.d) {
            *o = (x.v * dy - self.v * dx) / r2;
        }
        Dual {
            v: self.v.atan2(x.v),
            d,
        }
    }
}

impl Add for Dual {
    type Output = Dual;
    #[inline]
    fn add(self, o: Dual) -> Dual {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(&o.d) {
            *a += b;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl AddAssign for Dual {
    #[inline]
    fn add_assign(&mut self, o: Dual) {
        *self = *self + o;
    }
}

impl Sub for Dual {
    type Output = Dual;
    #[inline]
    fn sub(self, o: Dual) -> Dual {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(&o.d) {
            *a -= b;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl Mul for Dual {
    type Output = Dual;
    #[inline]
    fn mul(self, o: Dual) -> Dual {
        let mut d = [0.0; DERIVATIVES];
        for ((r, a), b) in d.iter_mut().zip(&self.d).zip(&o.d) {
            *r = a * o.v + self.v * b;
        }
        Dual { v: self.v * o.v, d }
    }
}

impl Mul<f64> for Dual {
    type Output = Dual;
    #[inline]
    fn mul(self, k: f64) -> Dual {
        Dual {
            v: self.v * k,
            d: self.d.map(|x| x * k),
        }
    }
}

impl Div for Dual {
    type Output = Dual;
    #[inline]
    fn div(self, o: Dual) -> Dual {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        let mut d = [0.0; DERIVATIVES];
        for ((r, a), b) in d.iter_mut().zip(&self.d).zip(&o.d) {
            *r = (a - q * b) * inv;
        }
        Dual { v: q, d }
    }
}

impl Neg for Dual {
    type Output = Dual;
    #[inline]
    fn neg(self) -> Dual {
        Dual {
            v: -self.v,
            d: self.d.map(|x| -x),
        }
    }
}

/// A 3-vector of dual numbers.
pub(crate) type V3 = [Dual; 3];

pub(crate) fn constant3(v: [f64; 3]) -> V3 {
    v.map(Dual::constant)
}

#[inline]
pub(crate) fn add(a: &V3, b: &V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub(crate) fn sub(a: &V3, b: &V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn scale(a: &V3, k: Dual) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[inline]
pub(crate) fn scale_f(a: &V3, k: f64) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[inline]
pub(crate) fn dot(a: &V3, b: &V3) -> Dual {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn normalize(a: &V3) -> V3 {
    let inv = Dual::constant(1.0) / dot(a, a).sqrt();
    scale(a, inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_composite_function_match_the_closed_form() {
        // f(x, y) = atan2(y, x)·exp(x)·√(x² + y²) / (1 + sin y): ∂f/∂x, ∂f/∂y by hand.
        let (x0, y0) = (0.7, -0.3);
        let (x, y) = (Dual::variable(x0, 0), Dual::variable(y0, 1));
        let one = Dual::constant(1.0);
        let f = y.atan2(x) * x.exp() * (x * x + y * y).sqrt() / (one + y.sin_cos().0);
        let (a, e, r, s) = (
            f64::atan2(y0, x0),
            f64::exp(x0),
            x0.hypot(y0),
            1.0 + y0.sin(),
        );
        let r2 = r * r;
        let dfdx = ((-y0 / r2) * e * r + a * e * r + a * e * x0 / r) / s;
        let dfdy = ((x0 / r2) * e * r + a * e * y0 / r) / s - a * e * r * y0.cos() / (s * s);
        assert!((f.v - a * e * r / s).abs() < 1e-15);
        assert!((f.d[0] - dfdx).abs() < 1e-14, "{} {dfdx}", f.d[0]);
        assert!((f.d[1] - dfdy).abs() < 1e-14, "{} {dfdy}", f.d[1]);
        assert!(f.d[2..].iter().all(|&v| v == 0.0));
    }
}
