//! Reproducible random models inside the supported parameter ranges
//! (README, "Supported models").

/// SplitMix64: ten reproducible draws need no random-number crate.
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn within(&mut self, (lo, hi): (f64, f64)) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// The supported ranges (also in the README).
pub const LEG_STIFFNESS: (f64, f64) = (8.0, 14.0);
pub const SWING_STIFFNESS: (f64, f64) = (15.0, 25.0);
pub const PITCH_INERTIA: (f64, f64) = (1.5, 2.5);
pub const LEG_LENGTH: (f64, f64) = (0.9, 1.1);
pub const COM_FROM_HIND_HIP: (f64, f64) = (0.45, 0.55);
pub const STIFFNESS_RATIO: (f64, f64) = (0.8, 1.25);

/// A model drawn inside the supported ranges.
pub fn model_params(rng: &mut SplitMix) -> gaitd_core::model::ModelParams {
    gaitd_core::model::ModelParams {
        leg_stiffness: rng.within(LEG_STIFFNESS),
        swing_stiffness: rng.within(SWING_STIFFNESS),
        pitch_inertia: rng.within(PITCH_INERTIA),
        leg_length: rng.within(LEG_LENGTH),
        com_from_hind_hip: rng.within(COM_FROM_HIND_HIP),
        stiffness_ratio: rng.within(STIFFNESS_RATIO),
    }
}
