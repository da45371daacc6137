//! Questions asked of a finished atlas: which gait at which speeds, and
//! the orbits of a gait at an exact speed (corrected from the atlas's).

use super::*;

impl Atlas {
    /// Every gait the atlas has (in the order of [`Gait::ALL`]) with the
    /// apex speed intervals where it exists: the atlas's answer to "which
    /// gait at which speed" (MODEL.md §4).
    pub fn gait_intervals(&self) -> std::collections::BTreeMap<Gait, Vec<(f64, f64)>> {
        Gait::ALL
            .into_iter()
            .map(|gait| (gait, self.intervals(gait)))
            .filter(|(_, intervals)| !intervals.is_empty())
            .collect()
    }

    /// The speed intervals (merged, ascending) where `gait` exists: the
    /// runs of consecutive orbits of the gait along each branch. A run
    /// next to a junction of its branch (an orbit of a more symmetric gait:
    /// the daughter's bifurcation point, where it returns into its parent
    /// or crosses another subspace, [`Branch::is_junction`]) reaches the junction's
    /// speed, as a run next to a located gait switch reaches the switch's:
    /// a pitchfork's daughters are even in the symmetry they break, so
    /// their speed is extremal there and the interval ends at it, not at
    /// the first sample beside it. Speed folds are located orbits too
    /// (`continuation`), so no end of an interval is a sample's.
    ///
    /// Each run gives the interval from its lowest to its highest apex
    /// speed; intervals of all branches that overlap (to 1e-9) are
    /// merged. Speeds are apex `dx`, in sqrt(g l0); empty if the atlas has no orbit of the
    /// gait.
    ///
    /// Intervals are clipped to the forward window, apex speed >= 0 (a
    /// branch may dip just below 0 before it turns, e.g. pronking from
    /// -0.015: those orbits move backwards and are not answered), and an
    /// interval of zero width (a run of one orbit, or one that lay below
    /// 0) is left out: every interval has `0 <= lo < hi`.
    ///
    /// ```
    /// use gaitd_core::{atlas, AtlasOptions, Gait, ModelParams, Silent};
    ///
    /// let model = ModelParams::default().build()?;
    /// let options = AtlasOptions { max_speed: 6.0, ..AtlasOptions::default() };
    /// let atlas = atlas::compute(&model, &options, &Silent)?;
    /// // Bounding branches off pronking at point A, apex speed 4.43 (MODEL.md §4), and
    /// // folds back below it before turning to higher speeds.
    /// let a = atlas.bifurcations.iter().find(|b| b.label == "A").unwrap();
    /// assert!((a.speed - 4.43).abs() < 0.01);
    /// let bg = atlas.intervals(Gait::BG);
    /// assert!(bg.iter().any(|&(lo, hi)| lo < a.speed - 0.1 && hi > 6.0), "{bg:?}");
    /// assert!(bg.windows(2).all(|w| w[0].1 < w[1].0)); // ascending, disjoint
    /// // Pronking runs from the in-place hop (speed 0) through A.
    /// let pf = atlas.intervals(Gait::PF);
    /// assert!(pf[0].0 < 0.1 && pf.iter().any(|&(lo, hi)| lo < a.speed && a.speed < hi));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn intervals(&self, gait: Gait) -> Vec<(f64, f64)> {
        let mut raw = Vec::new();
        for branch in &self.branches {
            let mut run: Option<(f64, f64)> = None;
            // The speed of a junction just passed, where a run may start.
            let mut junction: Option<f64> = None;
            let widen = |(a, b): (f64, f64), v: f64| (a.min(v), b.max(v));
            for o in &branch.orbits {
                // A located gait switch (pitch rate zero) ends the runs of
                // both gaits it separates.
                if crate::gait::counts_as(o.gait, o.orbit.pitch_rate(), gait) {
                    let start = run.or(junction.map(|v| (v, v)));
                    run = Some(start.map_or((o.speed, o.speed), |r| widen(r, o.speed)));
                    junction = None;
                } else {
                    let at_junction = branch.is_junction(o);
                    if let Some(r) = run.take() {
                        raw.push(if at_junction { widen(r, o.speed) } else { r });
                    }
                    junction = at_junction.then_some(o.speed);
                }
            }
            if let Some(r) = run {
                raw.push(r);
            }
        }
        raw.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for (a, b) in raw {
            match merged.last_mut() {
                Some(last) if a <= last.1 + 1e-9 => last.1 = last.1.max(b),
                _ => merged.push((a, b)),
            }
        }
        // The forward window: no negative speeds, no entries of zero width
        // (to the 1e-9 the runs are merged at: a run that only touches
        // the window, such as one ending at a gait switch on the in-place
        // hop, where time reversal makes the pitch rate zero).
        merged
            .into_iter()
            .map(|(a, b)| (a.max(0.0), b))
            .filter(|&(a, b)| b > a + 1e-9)
            .collect()
    }

    /// The orbit of `gait` at apex speed `speed` exactly: the first of
    /// [`Atlas::solve_all`] (the most stable).
    pub fn solve(&self, gait: Gait, speed: f64) -> Result<Solution, SolveError> {
        let mut all = self.solve_all(gait, speed)?;
        Ok(all.swap_remove(0))
    }

    /// Every orbit of `gait` at apex speed `speed` exactly: for each pair
    /// of consecutive atlas orbits of that gait whose speeds bracket it (on
    /// different branches, on the symmetry images of a branch, or on one
    /// branch past its folds), the interpolated guess corrected under the
    /// speed constraint in the branch's subspace; kept if it is of the
    /// gait, periodic to 1e-9 and admissible (the corrector refuses
    /// anything else). Orbits found twice are kept once. Sorted most
    /// stable first: smallest spectral radius (unknown last), then branch.
    /// Never empty when `Ok`. The orbits are of the atlas's own model.
    pub fn solve_all(&self, gait: Gait, speed: f64) -> Result<Vec<Solution>, SolveError> {
        let model = &self.model;
        let absent = || SolveError::GaitAbsent {
            gait,
            speed,
            intervals: self.intervals(gait),
        };
        let mut candidates: Vec<(usize, OrbitVector)> = Vec::new();
        for branch in &self.branches {
            let orbits = &branch.orbits;
            // Whether orbit `k` is a turn of the branch in speed (both
            // neighbours on one side of it).
            let turn = |k: usize| -> bool {
                k > 0
                    && k + 1 < orbits.len()
                    && (orbits[k - 1].speed - orbits[k].speed) * (orbits[k + 1].speed - orbits[k].speed) > 0.0
            };
            // A closed branch (it came back by its start) also brackets
            // the speeds between its last orbit and its start, the stretch
            // where the loop closes: on a random model's bounding loop the
            // orbits there (4.58 to 4.65 on one side of its fold) were not
            // answered unless another walk had passed them.
            let closes = matches!(branch.stop_reason, StopReason::FoldBackToStart) && orbits.len() >= 4;
            let start = usize::from(branch.from_bifurcation.is_some());
            let pairs = (0..orbits.len().saturating_sub(1))
                .map(|k| (k, k + 1))
                .chain(closes.then(|| (orbits.len() - 1, start)));
            for (k, m) in pairs {
                let (a, b) = (&orbits[k], &orbits[m]);
                let of = |o: &BranchOrbit| crate::gait::counts_as(o.gait, o.orbit.pitch_rate(), gait);
                // A junction bounds the gait's interval (`intervals`), so
                // a pair of one orbit of the gait and a junction brackets
                // speeds of the gait too.
                let bounds = |o: &BranchOrbit| of(o) || branch.is_junction(o);
                if !(of(a) || of(b)) || !bounds(a) || !bounds(b) {
                    continue;
                }
                let (lo, hi) = if a.speed <= b.speed { (a, b) } else { (b, a) };
                if speed < lo.speed - 1e-12 || speed > hi.speed + 1e-12 {
                    continue;
                }
                let span = hi.speed - lo.speed;
                let w = if span > 0.0 { (speed - lo.speed) / span } else { 0.0 };
                // Beside a fold the speed is quadratic in arclength, so
                // the orbit is a square root of the speed away from it
                // (linear weights put the guess on the fold, where the
                // speed-constrained Jacobian is singular).
                let fold_at = [(k, a, b), (m, b, a)].into_iter().find(|&(i, _, _)| turn(i));
                let guess = match fold_at {
                    Some((_, f, other)) => {
                        let reach = other.speed - f.speed;
                        let w = if reach != 0.0 {
                            ((speed - f.speed) / reach).clamp(0.0, 1.0).sqrt()
                        } else {
                            0.0
                        };
                        OrbitVector(f.orbit.0 * (1.0 - w) + other.orbit.0 * w)
                    }
                    None => OrbitVector(lo.orbit.0 * (1.0 - w) + hi.orbit.0 * w),
                };
                candidates.push((branch.id, guess));
            }
        }
        if candidates.is_empty() {
            return Err(absent());
        }
        let mut found: Vec<Solution> = Vec::new();
        let mut last_reason = String::new();
        for (branch_id, guess) in candidates {
            let subspace = self.branches[branch_id].subspace;
            let corrector = Corrector::default().with_basis(Some(subspace.basis()));
            match corrector.correct(model, &guess, &Constraint::Speed(speed)) {
                Ok(out) if crate::gait::is_of(&out.orbit, gait) => {
                    let orbit = match describe(model, &out.orbit) {
                        Ok(o) => o,
                        Err(e) => {
                            last_reason = e.to_string();
                            continue;
                        }
                    };
                    // Only an orbit that is periodic to 1e-9 is an answer.
                    if !(orbit.max_abs_residual <= 1e-9) {
                        last_reason = format!("the corrected orbit has residual {:e}", orbit.max_abs_residual);
                        continue;
                    }
                    let seen = found.iter().any(|f| same_orbit(&f.orbit.orbit, &orbit.orbit));
                    if !seen {
                        found.push(Solution {
                            orbit,
                            branch: branch_id,
                        });
                    }
                }
                Ok(out) => last_reason = format!("the corrected orbit is {}", crate::gait::classify(&out.orbit)),
                Err(e) => last_reason = e.to_string(),
            }
        }
        if found.is_empty() {
            return Err(SolveError::Failed {
                gait,
                speed,
                reason: last_reason,
            });
        }
        let radius = |s: &Solution| s.orbit.spectral_radius.unwrap_or(f64::INFINITY);
        found.sort_by(|a, b| radius(a).total_cmp(&radius(b)).then(a.branch.cmp(&b.branch)));
        Ok(found)
    }
}

/// Whether two orbits are one (the 22 numbers within 1e-7, event times
/// compared modulo the period).
pub(super) fn same_orbit(a: &OrbitVector, b: &OrbitVector) -> bool {
    use crate::orbit::layout::{wrap_time, PERIOD, PERIODIC_DIM};
    let states = (0..PERIODIC_DIM).all(|i| (a.0[i] - b.0[i]).abs() <= 1e-7);
    let period = (a.0[PERIOD] - b.0[PERIOD]).abs() <= 1e-7;
    let times =
        (PERIODIC_DIM..PERIOD).all(|i| (wrap_time(a.0[i], a.period()) - wrap_time(b.0[i], b.period())).abs() <= 1e-7);
    states && period && times
}
