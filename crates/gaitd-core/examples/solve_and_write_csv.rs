//! Bounding (BG) at 8 m/s for a 12 kg robot with 0.3 m legs (the paper's
//! reference model at this size), written as a 500 Hz CSV reference for
//! a controller (one stride).
//!
//! `cargo run --release -p gaitd-core --example solve_and_write_csv > bg.csv`

use gaitd_core::{solve, trajectory, Gait, Robot, Silent};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = Robot {
        mass_kg: 12.0,
        leg_length_m: 0.3,
        torso_length_m: None,
        gravity: 9.81,
        leg_stiffness_n_per_m: 3924.0,
        pitch_inertia_kg_m2: 2.16,
        com_from_hind_hip_m: 0.15,
        swing_frequency_hz: 4.07,
        stiffness_ratio: 1.0,
    };
    let params = robot.to_params()?;
    let units = robot.units(&params);
    let speed = gaitd_core::robot::model_speed(8.0, &units);
    let solution = solve(&params, Gait::BG, speed, &Silent)?;
    let model = params.build()?;
    let scaling = robot.scaling();
    let stride = trajectory::sample(&model, &solution.orbit.orbit, 500.0, 1, Some(&scaling))?;
    eprintln!(
        "BG at {:.3} m/s: period {:.4} s, {} samples, max |residual| {:.1e}",
        speed * units.speed,
        solution.orbit.period * units.time,
        stride.samples.len(),
        solution.orbit.max_abs_residual
    );
    stride.write_csv(std::io::stdout().lock())?;
    Ok(())
}
