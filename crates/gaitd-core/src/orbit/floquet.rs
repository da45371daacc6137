//! Floquet multipliers of the apex-to-apex return map, from the exact
//! Jacobian of the residual.
//!
//! Split the unknowns into the 13 initial states `z` and the 9 times `w`
//! (8 events and T), and the residuals into periodicity `S(z, w) - z` and
//! the 9 conditions `c(z, w)` (ground at each event, `dy(T) = 0`). The
//! conditions fix `w(z)` near an orbit, so the return map is
//! `P(z) = S(z, w(z))` with
//!
//! ```text
//! DP = S_z - S_w C_w^{-1} C_z.
//! ```
//!
//! `P` lands on the section `dy = 0`, so the dy row and column are dropped:
//! the 12 multipliers are those of the map on the section. One is the
//! trivial multiplier 1 of a conservative system (the family direction);
//! the stability verdict ignores it.

use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use super::layout::{DY, ORBIT_DIM, PERIODIC_DIM};

/// Multipliers of an orbit and the verdict.
#[derive(Clone, Debug, Serialize)]
pub struct Floquet {
    /// The 12 multipliers as (re, im), largest modulus first.
    pub multipliers: Vec<[f64; 2]>,
    /// Index in `multipliers` of the trivial multiplier (the one nearest 1).
    pub trivial: usize,
    /// Largest modulus among the non-trivial multipliers.
    pub spectral_radius: f64,
    /// All non-trivial multipliers on or inside the unit circle (1e-6).
    pub stable: bool,
}

/// The return-map Jacobian `DP` on the section (12 x 12), from the full
/// 22 x 22 residual Jacobian. `None` if the timing block is singular.
pub(crate) fn return_map_jacobian(jacobian: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    assert_eq!(jacobian.shape(), (ORBIT_DIM, ORBIT_DIM));
    let n = PERIODIC_DIM;
    let w = ORBIT_DIM - n;
    let s_z = jacobian.view((0, 0), (n, n)) + DMatrix::<f64>::identity(n, n);
    let s_w = jacobian.view((0, n), (n, w)).into_owned();
    let c_z = jacobian.view((n, 0), (w, n)).into_owned();
    let c_w = jacobian.view((n, n), (w, w)).into_owned();
    let x = c_w.lu().solve(&c_z)?;
    let dp = s_z - s_w * x;
    let keep: Vec<usize> = (0..n).filter(|&i| i != DY).collect();
    Some(DMatrix::from_fn(keep.len(), keep.len(), |i, j| dp[(keep[i], keep[j])]))
}

/// Multipliers and stability of the orbit with full Jacobian `jacobian`.
pub fn multipliers(jacobian: &DMatrix<f64>) -> Option<Floquet> {
    if jacobian.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let dp = return_map_jacobian(jacobian)?;
    if dp.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // `complex_eigenvalues()` iterates the Schur QR sweeps without a bound
    // and can spin forever on a nearly defective matrix; bound them. At a
    // bifurcation point (the trivial multiplier doubled, a Jordan block)
    // the sweeps may not settle to machine precision within the bound: a
    // looser threshold then (a subdiagonal of 1e-13 relative moves the
    // double multiplier by about its square root, 3.4e-7).
    let schur = [1.0, 64.0, 512.0]
        .iter()
        .find_map(|&factor| nalgebra::linalg::Schur::try_new(dp.clone(), factor * f64::EPSILON, 10_000))?;
    let eig = schur.complex_eigenvalues();
    let mut values: Vec<Complex<f64>> = eig.iter().copied().collect();
    if values.iter().any(|v| !v.re.is_finite() || !v.im.is_finite()) {
        return None;
    }
    values.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let trivial = values
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - 1.0).norm().total_cmp(&(b.1 - 1.0).norm()))
        .map(|(i, _)| i)?;
    let spectral_radius = values
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != trivial)
        .map(|(_, v)| v.norm())
        .fold(0.0, f64::max);
    if !spectral_radius.is_finite() {
        return None;
    }
    Some(Floquet {
        multipliers: values.iter().map(|v| [v.re, v.im]).collect(),
        trivial,
        spectral_radius,
        stable: spectral_radius <= 1.0 + 1e-6,
    })
}

/// The spectral radius of a list of multipliers (re, im) of a
/// conservative return map: the largest modulus but the trivial
/// multiplier's (the one nearest 1). `None` for an empty list.
pub(crate) fn spectral_radius_of(multipliers: &[[f64; 2]]) -> Option<f64> {
    let distance_to_one = |m: &[f64; 2]| (m[0] - 1.0).hypot(m[1]);
    let trivial = multipliers
        .iter()
        .enumerate()
        .min_by(|a, b| distance_to_one(a.1).total_cmp(&distance_to_one(b.1)))?
        .0;
    Some(
        multipliers
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != trivial)
            .map(|(_, m)| m[0].hypot(m[1]))
            .fold(0.0, f64::max),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_nan_eigenvalue_gives_none_instead_of_panicking() {
        let mut j = DMatrix::<f64>::identity(ORBIT_DIM, ORBIT_DIM);
        j[(0, 1)] = f64::NAN;
        assert!(multipliers(&j).is_none());
    }

    #[test]
    fn identity_return_map_is_marginally_stable() {
        // J = 0 in the periodicity block means DP = I on the section.
        let mut j = DMatrix::<f64>::zeros(ORBIT_DIM, ORBIT_DIM);
        for i in PERIODIC_DIM..ORBIT_DIM {
            j[(i, i)] = 1.0;
        }
        let f = multipliers(&j).unwrap();
        assert_eq!(f.multipliers.len(), 12);
        assert!(f.stable);
        assert!((f.spectral_radius - 1.0).abs() < 1e-12);
        assert_eq!(spectral_radius_of(&f.multipliers), Some(f.spectral_radius));
        assert_eq!(spectral_radius_of(&[]), None);
    }
}
