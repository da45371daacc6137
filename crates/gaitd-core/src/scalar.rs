//! The number types the numerical core runs on: plain `f64`, and forward-mode
//! dual numbers [`Dual<N>`] that carry `N` exact directional derivatives.
//!
//! Everything from the equations of motion through the integrator to the
//! residual is generic over [`Scalar`], so one code path gives both the
//! stride map and its exact Jacobian.
//!
//! Why not the `num-dual` crate: its `DualSVec` keeps the derivative part in
//! an `Option<SVector>` so that every arithmetic operation branches on
//! presence, and it brings the whole `DualNum` trait tower (hyper-duals,
//! `nalgebra::ComplexField`) that the integrator does not need. The stride
//! Jacobian is the inner loop of every continuation step, so the derivative
//! part here is a plain `[f64; N]` that the compiler unrolls and vectorises.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real number type the core can compute with: `f64`, or a dual number
/// whose real part drives every decision (branching, step-size control).
pub trait Scalar:
    Copy
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign<f64>
{
    /// A constant (zero derivative part).
    fn cst(value: f64) -> Self;
    /// The real part.
    fn re(self) -> f64;
    /// `value` whose derivative along the first direction is `slope` (a
    /// model coefficient differentiated in a parameter); `f64` has no
    /// derivative part and drops it.
    fn with_slope(value: f64, slope: f64) -> Self;
    /// Sine and cosine at once (on a dual number, derivative parts by the chain rule).
    fn sin_cos(self) -> (Self, Self);
    /// Square root (on a dual number, derivative parts by the chain rule).
    fn sqrt(self) -> Self;
    /// Sine, from [`Scalar::sin_cos`].
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    /// Cosine, from [`Scalar::sin_cos`].
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// Reciprocal, `1 / self`.
    fn recip(self) -> Self;
    /// `self + a * b`, the integrator's inner operation.
    fn mul_add_f64(self, a: f64, b: Self) -> Self {
        self + b * a
    }
}

impl Scalar for f64 {
    #[inline(always)]
    fn cst(value: f64) -> Self {
        value
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self
    }
    #[inline(always)]
    fn with_slope(value: f64, _slope: f64) -> Self {
        value
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        // libm, not `f64::sin_cos`: glibc saves and restores the rounding
        // mode around each call. The dual numbers take theirs from here.
        libm::sincos(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        1.0 / self
    }
    #[inline(always)]
    fn mul_add_f64(self, a: f64, b: Self) -> Self {
        self + a * b
    }
}

/// A forward-mode dual number `re + sum_k eps[k] e_k` with `e_j e_k = 0`:
/// arithmetic on it propagates `N` directional derivatives exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value, the real part: what every decision is taken on.
    pub re: f64,
    /// The derivative parts: `eps[k]` is the derivative along direction `k`.
    pub eps: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The independent variable number `index` with value `re`.
    pub fn variable(re: f64, index: usize) -> Self {
        let mut eps = [0.0; N];
        eps[index] = 1.0;
        Dual { re, eps }
    }

    /// A value with the given derivative part.
    pub fn new(re: f64, eps: [f64; N]) -> Self {
        Dual { re, eps }
    }

    #[inline(always)]
    fn chain(self, value: f64, derivative: f64) -> Self {
        let mut eps = self.eps;
        for e in eps.iter_mut() {
            *e *= derivative;
        }
        Dual { re: value, eps }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, rhs: Self) -> Self {
        self.re += rhs.re;
        for (a, b) in self.eps.iter_mut().zip(rhs.eps.iter()) {
            *a += *b;
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, rhs: Self) -> Self {
        self.re -= rhs.re;
        for (a, b) in self.eps.iter_mut().zip(rhs.eps.iter()) {
            *a -= *b;
        }
        self
    }
}

// The product rule adds: (a + a'e)(b + b'e) = ab + (a'b + ab')e.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, rhs: Self) -> Self {
        let eps = std::array::from_fn(|k| self.eps[k] * rhs.re + self.re * rhs.eps[k]);
        Dual {
            re: self.re * rhs.re,
            eps,
        }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, rhs: Self) -> Self {
        let inv = 1.0 / rhs.re;
        let re = self.re * inv;
        let eps = std::array::from_fn(|k| (self.eps[k] - re * rhs.eps[k]) * inv);
        Dual { re, eps }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        self.re = -self.re;
        for e in self.eps.iter_mut() {
            *e = -*e;
        }
        self
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, rhs: f64) -> Self {
        self.re += rhs;
        self
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, rhs: f64) -> Self {
        self.re -= rhs;
        self
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(mut self, rhs: f64) -> Self {
        self.re *= rhs;
        for e in self.eps.iter_mut() {
            *e *= rhs;
        }
        self
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, rhs: f64) -> Self {
        self * (1.0 / rhs)
    }
}

impl<const N: usize> AddAssign for Dual<N> {
    #[inline(always)]
    fn add_assign(&mut self, rhs: Self) {
        *self = *self + rhs;
    }
}

impl<const N: usize> SubAssign for Dual<N> {
    #[inline(always)]
    fn sub_assign(&mut self, rhs: Self) {
        *self = *self - rhs;
    }
}

impl<const N: usize> MulAssign<f64> for Dual<N> {
    #[inline(always)]
    fn mul_assign(&mut self, rhs: f64) {
        *self = *self * rhs;
    }
}

impl<const N: usize> Scalar for Dual<N> {
    #[inline(always)]
    fn cst(value: f64) -> Self {
        Dual {
            re: value,
            eps: [0.0; N],
        }
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self.re
    }
    #[inline(always)]
    fn with_slope(value: f64, slope: f64) -> Self {
        let mut eps = [0.0; N];
        if let Some(first) = eps.first_mut() {
            *first = slope;
        }
        Dual { re: value, eps }
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = Scalar::sin_cos(self.re);
        (self.chain(s, c), self.chain(c, -s))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        self.chain(r, 0.5 / r)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        let inv = 1.0 / self.re;
        self.chain(inv, -inv * inv)
    }
    #[inline(always)]
    fn mul_add_f64(mut self, a: f64, b: Self) -> Self {
        self.re += a * b.re;
        for k in 0..N {
            self.eps[k] += a * b.eps[k];
        }
        self
    }
}

/// A hyper-dual number `re + e1 ε1 + e2 ε2 + e12 ε1ε2` with `ε1² = ε2² = 0`
/// (Fike & Alonso 2011): arithmetic on it carries the first derivatives
/// along two directions and the exact mixed second derivative `e12`
/// (no truncation, no cancellation). The second derivatives of the
/// residual a bifurcation point's sensitivity needs
/// ([`crate::orbit::jacobian::mixed_second_derivative`]) come from one
/// stride on these; the solvers never use them.
///
/// Why not nested [`Dual`]s: `Dual` keeps its derivative parts as `f64`
/// so that the Jacobian's inner loop stays plain arithmetic; a hyper-dual
/// is the one extra type that second derivatives need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HyperDual {
    /// The value, the real part: what every decision is taken on.
    pub re: f64,
    /// The derivative along the first direction (the one a model's
    /// coefficients carry with [`Scalar::with_slope`]).
    pub e1: f64,
    /// The derivative along the second direction.
    pub e2: f64,
    /// The mixed second derivative along both directions.
    pub e12: f64,
}

impl HyperDual {
    /// `re` with first derivatives `e1`, `e2` and no mixed part.
    pub fn new(re: f64, e1: f64, e2: f64) -> Self {
        HyperDual { re, e1, e2, e12: 0.0 }
    }

    /// `f(self)` from `f`, `f'` and `f''` at the real part.
    #[inline(always)]
    fn chain(self, value: f64, first: f64, second: f64) -> Self {
        HyperDual {
            re: value,
            e1: first * self.e1,
            e2: first * self.e2,
            e12: first * self.e12 + second * self.e1 * self.e2,
        }
    }
}

impl Add for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        HyperDual {
            re: self.re + b.re,
            e1: self.e1 + b.e1,
            e2: self.e2 + b.e2,
            e12: self.e12 + b.e12,
        }
    }
}

impl Sub for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        HyperDual {
            re: self.re - b.re,
            e1: self.e1 - b.e1,
            e2: self.e2 - b.e2,
            e12: self.e12 - b.e12,
        }
    }
}

impl Mul for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        HyperDual {
            re: self.re * b.re,
            e1: self.re * b.e1 + self.e1 * b.re,
            e2: self.re * b.e2 + self.e2 * b.re,
            e12: self.re * b.e12 + self.e1 * b.e2 + self.e2 * b.e1 + self.e12 * b.re,
        }
    }
}

impl Div for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        // Times the reciprocal, whose second derivative `recip` carries.
        Mul::mul(self, b.recip())
    }
}

impl Neg for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self * -1.0
    }
}

impl Add<f64> for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, b: f64) -> Self {
        self.re += b;
        self
    }
}

impl Sub<f64> for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, b: f64) -> Self {
        self.re -= b;
        self
    }
}

impl Mul<f64> for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn mul(self, b: f64) -> Self {
        HyperDual {
            re: self.re * b,
            e1: self.e1 * b,
            e2: self.e2 * b,
            e12: self.e12 * b,
        }
    }
}

impl Div<f64> for HyperDual {
    type Output = Self;
    #[inline(always)]
    fn div(self, b: f64) -> Self {
        self * (1.0 / b)
    }
}

impl AddAssign for HyperDual {
    #[inline(always)]
    fn add_assign(&mut self, b: Self) {
        *self = *self + b;
    }
}

impl SubAssign for HyperDual {
    #[inline(always)]
    fn sub_assign(&mut self, b: Self) {
        *self = *self - b;
    }
}

impl MulAssign<f64> for HyperDual {
    #[inline(always)]
    fn mul_assign(&mut self, b: f64) {
        *self = *self * b;
    }
}

impl Scalar for HyperDual {
    #[inline(always)]
    fn cst(value: f64) -> Self {
        HyperDual::new(value, 0.0, 0.0)
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self.re
    }
    #[inline(always)]
    fn with_slope(value: f64, slope: f64) -> Self {
        HyperDual::new(value, slope, 0.0)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = Scalar::sin_cos(self.re);
        (self.chain(s, c, -s), self.chain(c, -s, -c))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        self.chain(r, 0.5 / r, -0.25 / (r * r * r))
    }
    #[inline(always)]
    fn recip(self) -> Self {
        let inv = 1.0 / self.re;
        self.chain(inv, -inv * inv, 2.0 * inv * inv * inv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dual_derivatives_match_calculus() {
        let x = Dual::<2>::variable(0.7, 0);
        let y = Dual::<2>::variable(1.3, 1);
        let f = (x * y).sin() + x / y + y.sqrt() * 2.0 - x.recip();
        let (xr, yr) = (0.7_f64, 1.3_f64);
        let dfdx = (xr * yr).cos() * yr + 1.0 / yr + 1.0 / (xr * xr);
        let dfdy = (xr * yr).cos() * xr - xr / (yr * yr) + 1.0 / yr.sqrt();
        assert!((f.eps[0] - dfdx).abs() < 1e-14);
        assert!((f.eps[1] - dfdy).abs() < 1e-14);
    }

    #[test]
    fn hyper_dual_mixed_second_derivatives_match_calculus() {
        // f(x, y) = sin(x y) + x / y + 2 sqrt(y) - 1/x + cos(x) y, with
        // ε1 along x and ε2 along y: e12 = d²f/dx dy.
        let (xr, yr) = (0.7_f64, 1.3_f64);
        let x = HyperDual::new(xr, 1.0, 0.0);
        let y = HyperDual::new(yr, 0.0, 1.0);
        let f = (x * y).sin() + x / y + y.sqrt() * 2.0 - x.recip() + x.cos() * y;
        let dfdx = (xr * yr).cos() * yr + 1.0 / yr + 1.0 / (xr * xr) - xr.sin() * yr;
        let dfdy = (xr * yr).cos() * xr - xr / (yr * yr) + 1.0 / yr.sqrt() + xr.cos();
        let dfdxdy = -(xr * yr).sin() * xr * yr + (xr * yr).cos() - 1.0 / (yr * yr) - xr.sin();
        assert!((f.e1 - dfdx).abs() < 1e-14);
        assert!((f.e2 - dfdy).abs() < 1e-14);
        assert!((f.e12 - dfdxdy).abs() < 1e-14, "{} vs {dfdxdy}", f.e12);
        // Both directions along x: e12 = d²f/dx² (recip's and sqrt's second derivatives).
        let x = HyperDual::new(xr, 1.0, 1.0);
        let g = x.recip() + x.sqrt() * x;
        let d2 = 2.0 / (xr * xr * xr) + 0.75 / xr.sqrt();
        assert!((g.e12 - d2).abs() < 1e-13, "{} vs {d2}", g.e12);
    }
}
