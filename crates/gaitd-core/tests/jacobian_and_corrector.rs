//! The exact Jacobian against finite differences, and the corrector on
//! perturbed reference orbits.

mod common;

use gaitd_core::gait::Subspace;
use gaitd_core::integrate::Dop853;
use gaitd_core::model::Model;
use gaitd_core::orbit::admissible::assess;
use gaitd_core::orbit::jacobian::{finite_difference_jacobian, linearize, linearize_in, linearize_through_stride};
use gaitd_core::orbit::stride::{max_abs, residual, simulate};
use gaitd_core::orbit::{Constraint, Corrector, OrbitVector};

/// A deterministic perturbation of size `size` in every component.
fn perturb(orbit: &OrbitVector, size: f64, seed: u64) -> OrbitVector {
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut out = *orbit;
    for v in out.0.iter_mut() {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let unit = ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
        *v += size * unit;
    }
    out
}

#[test]
fn jacobian_matches_central_differences() {
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let solver = Dop853::default();
    for name in common::BRANCHES {
        let branch = common::load(&dir, name);
        for &i in &[branch.orbits.len() / 3, 2 * branch.orbits.len() / 3] {
            let u = *branch.orbits[i].as_array();
            let exact = linearize(&model, &solver, &u).unwrap().jacobian;
            let fd = finite_difference_jacobian(&model, &solver, &u, 1e-6).unwrap();
            let scale = exact.abs().max();
            let diff = (&exact - &fd).abs().max();
            assert!(
                diff < 1e-6 * scale,
                "{name}[{i}]: max |J - J_fd| = {diff:e} (scale {scale:e})"
            );
        }
    }
}

#[test]
fn per_piece_composition_matches_duals_through_the_stride() {
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let solver = Dop853::default();
    for name in common::BRANCHES {
        let branch = common::load(&dir, name);
        for &i in &[0, branch.orbits.len() / 2, branch.orbits.len() - 1] {
            let u = *branch.orbits[i].as_array();
            for subspace in [Subspace::Full, Subspace::FrontSync, Subspace::HindSync] {
                let basis = subspace.basis();
                let composed = linearize_in(&model, &solver, &u, &basis).unwrap();
                let through = linearize_through_stride(&model, &solver, &u, &basis).unwrap();
                let scale = through.jacobian.abs().max();
                let diff = (&composed.jacobian - &through.jacobian).abs().max();
                assert!(
                    diff <= 1e-9 * scale,
                    "{name}[{i}] {subspace:?}: max difference {diff:e} (scale {scale:e})"
                );
                assert!((&composed.residual - &through.residual).abs().max() <= 1e-13);
                assert!((composed.final_x - through.final_x).abs() <= 1e-13);
            }
        }
    }
}

#[test]
fn corrector_brings_perturbed_orbits_back_to_their_branch() {
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let corrector = Corrector::default();
    for name in common::BRANCHES {
        let branch = common::load(&dir, name);
        let n = branch.orbits.len();
        for (k, &i) in [n / 5, n / 2, 4 * n / 5].iter().enumerate() {
            let reference = branch.orbits[i];
            let guess = perturb(&reference, 1e-3, (i * 7 + k) as u64);
            let out = corrector
                .correct(&model, &guess, &Constraint::None)
                .unwrap_or_else(|e| panic!("{name}[{i}]: {e}"));
            assert!(out.iterations <= 10, "{name}[{i}]: {} iterations", out.iterations);
            assert!(out.max_abs_residual <= 1e-10);
            assert!(max_abs(&residual(&model, out.orbit.as_array()).unwrap()) <= 1e-10);
            // Back on the branch: the corrected orbit is within the
            // perturbation of the reference one (the family direction may
            // slide it along the branch by about as much).
            let dist = out
                .orbit
                .0
                .iter()
                .zip(reference.0.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(dist < 2e-2, "{name}[{i}] moved {dist:e} away");

            // With a speed constraint: land on the requested speed.
            let speed = reference.speed() + 1e-3;
            let out = corrector
                .correct(&model, &guess, &Constraint::Speed(speed))
                .unwrap_or_else(|e| panic!("{name}[{i}] at speed {speed}: {e}"));
            assert!(out.iterations <= 10);
            assert!((out.orbit.speed() - speed).abs() <= 1e-9);
            assert!(out.max_abs_residual <= 1e-10);
            let dist = out
                .orbit
                .0
                .iter()
                .zip(reference.0.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(dist < 2e-2, "{name}[{i}] at speed moved {dist:e} away");
        }
    }
}

#[test]
fn moving_an_orbit_to_a_speed_closer_than_the_least_step_lands_on_it() {
    // It failed with "did not converge in 0 iterations" (a NaN residual)
    // when the target was within the walk's least step (1e-6) of the start.
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let corrector = Corrector::default();
    let start = common::load(&dir, "BG").orbits[10];
    let start = corrector
        .correct(&model, &start, &Constraint::Speed(start.speed()))
        .unwrap()
        .orbit;
    for offset in [0.0, 1e-9, -3e-8, 5e-7] {
        let target = start.speed() + offset;
        let moved = corrector.correct_to_speed(&model, &start, target).unwrap();
        assert!((moved.orbit.speed() - target).abs() <= 1e-12, "{offset}");
        assert!(moved.max_abs_residual <= 1e-9, "{offset}: {}", moved.max_abs_residual);
        assert!((moved.orbit.0 - start.0).norm() < 1e-4, "{offset}");
    }
}

#[test]
fn a_corrections_admissibility_and_residual_are_those_of_its_orbits_own_stride() {
    // The corrector assesses the converged orbit from the stride of its
    // last step when it expected that step to converge (simulated with
    // dense output), otherwise from a simulation of its own: either way
    // the verdict must be the orbit's, not a neighbouring iterate's. Guesses
    // from far (Newton, then chord steps) to near (converged at once).
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let corrector = Corrector::default();
    let solver = Dop853::default();
    for name in common::BRANCHES {
        let branch = common::load(&dir, name);
        let reference = branch.orbits[branch.orbits.len() / 3];
        for (k, size) in [1e-3, 1e-5, 1e-7, 1e-9, 0.0].into_iter().enumerate() {
            let guess = perturb(&reference, size, 31 + k as u64);
            let out = corrector
                .correct(&model, &guess, &Constraint::Speed(reference.speed() + size))
                .unwrap_or_else(|e| panic!("{name} from {size:e}: {e}"));
            let record = simulate(&model, &solver, out.orbit.as_array()).unwrap();
            assert_eq!(
                out.admissibility,
                assess(&model, out.orbit.as_array(), &record),
                "{name} from {size:e}"
            );
            assert_eq!(out.max_abs_residual, max_abs(&record.residual), "{name} from {size:e}");
        }
    }
}
