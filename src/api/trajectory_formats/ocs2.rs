//! `format=ocs2`: the contact schedule as OCS2's legged robots take it
//! (`ocs2_legged_robot`'s gait files and `ModeSchedule`):
//!
//! ```json
//! {"modeSequence": [12, 3, ...], "modeNames": ["LF_RF", "LH_RH", ...],
//!  "switchingTimes": [0, 0.081, ..., 0.29], "eventTimes": [0.081, ...],
//!  "legOrder": ["LF", "RF", "LH", "RH"], "legEvents": {"LF": {...}, ...},
//!  "period": 0.29, "strides": 1, "time_unit": "s", ...}
//! ```
//!
//! - `modeSequence`: one mode per phase of constant contacts, the contact
//!   flags as OCS2's mode number: bit 3 LF, bit 2 RF, bit 1 LH, bit 0 RH
//!   (`LF` = 8, ..., `STANCE` = 15, `FLY` = 0); `modeNames` the same as
//!   OCS2's names (`LF_RH`, `STANCE`, `FLY`);
//! - `switchingTimes`: the phases' bounds from 0 to `strides * period`
//!   (one more than the modes, as in a gait file); `eventTimes` the inner
//!   ones (as in a `ModeSchedule`);
//! - `legEvents`: every leg's `touchdown` and `liftoff` times.
//!
//! Legs: LF = FL (left front), RF = FR, LH = BL (left hind), RH = BR.
//! Times are in the trajectory's time unit (s with a scaling).

use gaitd_core::model::Leg;
use gaitd_core::orbit::stride::EventKind;
use gaitd_core::trajectory::TrajectoryEvent;

use super::{robot_leg_name, Provenance, ROBOT_LEG_ORDER};

/// OCS2's mode number of the legs in contact.
pub fn mode_number(contact: impl Fn(Leg) -> bool) -> u8 {
    ROBOT_LEG_ORDER
        .iter()
        .enumerate()
        .filter(|(_, &leg)| contact(leg))
        .map(|(i, _)| 8u8 >> i)
        .sum()
}

/// OCS2's name of a mode number: `STANCE`, `FLY`, or the legs in contact
/// joined by `_` (`LF_RH`).
pub fn mode_name(mode: u8) -> String {
    match mode {
        15 => "STANCE".to_string(),
        0 => "FLY".to_string(),
        _ => ROBOT_LEG_ORDER
            .iter()
            .enumerate()
            .filter(|(i, _)| mode & (8 >> i) != 0)
            .map(|(_, &leg)| robot_leg_name(leg))
            .collect::<Vec<_>>()
            .join("_"),
    }
}

/// Whether `leg` is in stance at phase `p` of a stride, from its touchdown
/// and liftoff phases (stance is `[touchdown, liftoff)`, cyclically).
fn in_stance(touchdown: f64, liftoff: f64, p: f64) -> bool {
    if touchdown <= liftoff {
        touchdown <= p && p < liftoff
    } else {
        p >= touchdown || p < liftoff
    }
}

/// The schedule: modes and switching times over `strides` strides of
/// `period` (events from [`gaitd_core::trajectory::events`]).
pub fn schedule(events: &[TrajectoryEvent], strides: usize, period: f64) -> (Vec<u8>, Vec<f64>) {
    let phase_of = |leg: Leg, kind: EventKind| {
        events
            .iter()
            .find(|e| e.leg == leg && e.kind == kind)
            .map(|e| e.phase)
            .unwrap_or(0.0)
    };
    let end = strides as f64 * period;
    let mut times: Vec<f64> = events.iter().map(|e| e.time).filter(|&t| t > 0.0 && t < end).collect();
    times.push(0.0);
    times.push(end);
    times.sort_by(f64::total_cmp);
    // Simultaneous events (to rounding) switch once.
    let tolerance = 1e-12 * end.max(1.0);
    times.dedup_by(|b, a| *b - *a <= tolerance);
    if let Some(last) = times.last_mut() {
        *last = end;
    }
    let mut modes = Vec::with_capacity(times.len());
    let mut bounds = vec![0.0];
    for pair in times.windows(2) {
        let middle = 0.5 * (pair[0] + pair[1]) / period;
        let p = middle - middle.floor();
        let mode = mode_number(|leg| {
            in_stance(
                phase_of(leg, EventKind::Touchdown),
                phase_of(leg, EventKind::Liftoff),
                p,
            )
        });
        if modes.last() == Some(&mode) {
            // No contact changed: the same phase goes on.
            *bounds.last_mut().expect("a bound") = pair[1];
        } else {
            modes.push(mode);
            bounds.push(pair[1]);
        }
    }
    (modes, bounds)
}

/// The document.
pub fn render(
    events: &[TrajectoryEvent],
    strides: usize,
    period: f64,
    time_unit: &str,
    provenance: &Provenance,
) -> Vec<u8> {
    let (modes, switching) = schedule(events, strides, period);
    let names: Vec<String> = modes.iter().map(|&m| mode_name(m)).collect();
    let mut legs = serde_json::Map::new();
    for leg in ROBOT_LEG_ORDER {
        let times = |kind: EventKind| -> Vec<f64> {
            events
                .iter()
                .filter(|e| e.leg == leg && e.kind == kind)
                .map(|e| e.time)
                .collect()
        };
        legs.insert(
            robot_leg_name(leg).to_string(),
            serde_json::json!({
                "leg": leg.name(),
                "touchdown": times(EventKind::Touchdown),
                "liftoff": times(EventKind::Liftoff),
            }),
        );
    }
    let body = serde_json::json!({
        "modeSequence": modes,
        "modeNames": names,
        "switchingTimes": switching,
        "eventTimes": switching[1..switching.len() - 1],
        "legOrder": ROBOT_LEG_ORDER.map(robot_leg_name),
        "modeBits": {"LF": 8, "RF": 4, "LH": 2, "RH": 1},
        "legEvents": legs,
        "period": period,
        "strides": strides,
        "time_unit": time_unit,
        "gait": provenance.gait,
        "orbit_id": provenance.orbit_id,
        "model_id": provenance.model_id,
    });
    serde_json::to_vec(&body).expect("numbers and strings")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_numbers_follow_ocs2() {
        assert_eq!(mode_number(|_| true), 15);
        assert_eq!(mode_number(|leg| leg == Leg::FL), 8);
        assert_eq!(mode_number(|leg| leg == Leg::BR), 1);
        assert_eq!(mode_number(|leg| matches!(leg, Leg::FL | Leg::BR)), 9);
        assert_eq!(mode_name(9), "LF_RH");
        assert_eq!(mode_name(6), "RF_LH");
        assert_eq!(mode_name(0), "FLY");
        assert!(in_stance(0.8, 0.2, 0.9) && in_stance(0.8, 0.2, 0.1) && !in_stance(0.8, 0.2, 0.5));
    }
}
