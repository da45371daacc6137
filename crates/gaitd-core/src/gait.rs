//! Gaits and symmetries (MODEL.md §3): classification of an orbit by which
//! legs are synchronised and the sign of the apex pitch rate, the leg
//! permutations an orbit has, its time-reversed image psi, and the linear
//! symmetry subspaces of the 22-number layout that continuation runs in.

use std::fmt;
use std::str::FromStr;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::model::{Leg, Model};
use crate::orbit::layout::{self, OrbitVector, ORBIT_DIM};
use crate::orbit::stride::{max_abs, residual};

/// The nine gaits of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Gait {
    /// Pronking: all four legs synchronised, no pitching.
    PF,
    /// Bounding, gathered suspension (left = right in both pairs, dphi > 0).
    BG,
    /// Bounding, extended suspension (dphi < 0).
    BE,
    /// Half-bounding with spread hind legs, gathered (front pair only).
    HG,
    /// Half-bounding with spread hind legs, extended.
    HE,
    /// Half-bounding with spread front legs, gathered (hind pair only).
    FG,
    /// Half-bounding with spread front legs, extended.
    FE,
    /// Galloping, gathered (no pair synchronised).
    GG,
    /// Galloping, extended.
    GE,
}

impl Gait {
    /// The gait across a change of sign of the apex pitch rate (gathered
    /// and extended, MODEL.md §3): BG and BE, HG and HE, FG and FE, GG and
    /// GE; `None` for pronking.
    pub fn across_pitch(self) -> Option<Gait> {
        Some(match self {
            Gait::PF => return None,
            Gait::BG => Gait::BE,
            Gait::BE => Gait::BG,
            Gait::HG => Gait::HE,
            Gait::HE => Gait::HG,
            Gait::FG => Gait::FE,
            Gait::FE => Gait::FG,
            Gait::GG => Gait::GE,
            Gait::GE => Gait::GG,
        })
    }

    /// The nine gaits in the order of the paper's table (MODEL.md §3), the order
    /// [`Atlas::gait_intervals`](crate::Atlas::gait_intervals) lists them in.
    pub const ALL: [Gait; 9] = [
        Gait::PF,
        Gait::BG,
        Gait::BE,
        Gait::HG,
        Gait::HE,
        Gait::FG,
        Gait::FE,
        Gait::GG,
        Gait::GE,
    ];

    /// The smallest continuation subspace whose branches hold this gait:
    /// a gait's orbits synchronise the pairs it names, so they lie on
    /// branches of this subspace or of one it contains (a targeted atlas,
    /// [`crate::atlas::AtlasOptions::scope`], follows only those). Pronking
    /// is held by the bounding subspace: off the centred model the
    /// pronking branch is continued there.
    pub fn scope(self) -> Subspace {
        match self {
            Gait::PF | Gait::BG | Gait::BE => Subspace::Bounding,
            Gait::HG | Gait::HE => Subspace::FrontSync,
            Gait::FG | Gait::FE => Subspace::HindSync,
            Gait::GG | Gait::GE => Subspace::Full,
        }
    }

    /// The paper's two-letter label, e.g. `"BG"`: the serde name, and what [`FromStr`] accepts
    /// (in any case).
    pub fn name(self) -> &'static str {
        match self {
            Gait::PF => "PF",
            Gait::BG => "BG",
            Gait::BE => "BE",
            Gait::HG => "HG",
            Gait::HE => "HE",
            Gait::FG => "FG",
            Gait::FE => "FE",
            Gait::GG => "GG",
            Gait::GE => "GE",
        }
    }

    /// The gait in words, e.g. `"bounding, gathered suspension"`.
    pub fn description(self) -> &'static str {
        match self {
            Gait::PF => "pronking",
            Gait::BG => "bounding, gathered suspension",
            Gait::BE => "bounding, extended suspension",
            Gait::HG => "half-bounding with spread hind legs, gathered suspension",
            Gait::HE => "half-bounding with spread hind legs, extended suspension",
            Gait::FG => "half-bounding with spread front legs, gathered suspension",
            Gait::FE => "half-bounding with spread front legs, extended suspension",
            Gait::GG => "galloping, gathered suspension",
            Gait::GE => "galloping, extended suspension",
        }
    }

    /// Every code with its meaning, for messages: `PF (pronking), BG
    /// (bounding, gathered suspension), ...`.
    pub fn codes() -> String {
        Gait::ALL
            .iter()
            .map(|g| format!("{} ({})", g.name(), g.description()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The smallest symmetry subspace that holds every orbit of this gait.
    pub fn subspace(self) -> Subspace {
        match self {
            Gait::PF => Subspace::Pronking,
            Gait::BG | Gait::BE => Subspace::Bounding,
            Gait::HG | Gait::HE => Subspace::FrontSync,
            Gait::FG | Gait::FE => Subspace::HindSync,
            Gait::GG | Gait::GE => Subspace::Full,
        }
    }
}

impl fmt::Display for Gait {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Gait {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Gait::ALL
            .iter()
            .copied()
            .find(|g| g.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                // Quote a short prefix only: the name may be anything.
                let shown: String = s.chars().take(16).collect();
                let more = if s.chars().count() > 16 { "..." } else { "" };
                format!("unknown gait `{shown}{more}`: must be a code, one of {}", Gait::codes())
            })
    }
}

/// Two legs are synchronised when their wrapped touchdown and liftoff
/// times agree within this fraction of the period.
pub const SYNC_TOLERANCE: f64 = 1e-6;
/// |dphi| at the apex below this counts as no pitching.
pub const PITCH_TOLERANCE: f64 = 1e-8;

/// Distance between two wrapped times on the circle of length `period`.
fn circular_distance(a: f64, b: f64, period: f64) -> f64 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d)
}

/// Whether legs `a` and `b` touch down and lift off together.
pub fn synchronised(orbit: &OrbitVector, a: Leg, b: Leg) -> bool {
    let t = orbit.period();
    let (td_a, lo_a) = orbit.stance_times(a.index());
    let (td_b, lo_b) = orbit.stance_times(b.index());
    circular_distance(td_a, td_b, t) <= SYNC_TOLERANCE * t && circular_distance(lo_a, lo_b, t) <= SYNC_TOLERANCE * t
}

/// How close to zero the apex pitch rate of a located gait switch is: an
/// orbit with `|dphi|` at most this lies where gathered meets extended
/// (BG and BE, HG and HE, ...), and counts as both ([`is_of`]).
pub const GAIT_SWITCH_PITCH_RATE: f64 = 1e-10;

/// Whether `orbit` is an orbit of `gait`: its own gait, or the gait across
/// the pitch-rate sign when it is a gait switch (`|dphi| <=`
/// [`GAIT_SWITCH_PITCH_RATE`]), which ends the intervals of both.
pub fn is_of(orbit: &OrbitVector, gait: Gait) -> bool {
    counts_as(classify(orbit), orbit.pitch_rate(), gait)
}

/// [`is_of`] for an orbit already classified as `own` with apex pitch
/// rate `pitch_rate`.
pub fn counts_as(own: Gait, pitch_rate: f64, gait: Gait) -> bool {
    own == gait || (pitch_rate.abs() <= GAIT_SWITCH_PITCH_RATE && own.across_pitch() == Some(gait))
}

/// The gait of one orbit (MODEL.md §3 table).
pub fn classify(orbit: &OrbitVector) -> Gait {
    let front = synchronised(orbit, Leg::FL, Leg::FR);
    let hind = synchronised(orbit, Leg::BL, Leg::BR);
    let fore_aft = synchronised(orbit, Leg::BL, Leg::FL);
    let dphi = orbit.pitch_rate();
    let gathered = dphi >= 0.0;
    match (hind, front) {
        (true, true) if fore_aft && dphi.abs() <= PITCH_TOLERANCE => Gait::PF,
        (true, true) => pick(gathered, Gait::BG, Gait::BE),
        (false, true) => pick(gathered, Gait::HG, Gait::HE),
        (true, false) => pick(gathered, Gait::FG, Gait::FE),
        (false, false) => pick(gathered, Gait::GG, Gait::GE),
    }
}

fn pick(gathered: bool, g: Gait, e: Gait) -> Gait {
    if gathered {
        g
    } else {
        e
    }
}

/// The legs in the order they touch down in the stride from the apex
/// (wrapped touchdown times; legs that land together in layout order,
/// BL, FL, BR, FR). A transverse gallop is e.g. `[BL, BR, FL, FR]`, a
/// rotary one `[BL, BR, FR, FL]`.
pub fn footfalls(orbit: &OrbitVector) -> [Leg; 4] {
    let mut legs = Leg::ALL;
    let t = orbit.period();
    let time = |leg: &Leg| orbit.stance_times(leg.index()).0;
    legs.sort_by(|a, b| {
        // Within the sync tolerance two touchdowns count as simultaneous.
        let (ta, tb) = (time(a), time(b));
        if (ta - tb).abs() <= SYNC_TOLERANCE * t {
            a.index().cmp(&b.index())
        } else {
            ta.total_cmp(&tb)
        }
    });
    legs
}

/// The suspension of an orbit read off its geometry at the apex: gathered
/// where the feet are closer together than the hips (hind feet ahead of
/// their hips relative to the front feet), extended where they are
/// farther apart. With hips at `d_i` along the torso the foot spread minus
/// the hip spread is `l (mean sin theta_front - mean sin theta_hind)`, so
/// the reading needs only the leg angles `theta_i = alpha_i + phi`.
///
/// The gait label ([`classify`]) follows the sign of dphi at the apex, as
/// the authors' code and the published data do; on the reference model
/// the readings agree, on an asymmetric one they can differ, so both are
/// reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Suspension {
    /// The feet closer together than the hips at the apex.
    Gathered,
    /// The feet farther apart than the hips at the apex.
    Extended,
}

impl Suspension {
    /// The serde name, `"gathered"` or `"extended"`.
    pub fn name(self) -> &'static str {
        match self {
            Suspension::Gathered => "gathered",
            Suspension::Extended => "extended",
        }
    }
}

/// The apex geometry's reading of the suspension (see [`Suspension`]).
pub fn suspension(orbit: &OrbitVector) -> Suspension {
    let phi = orbit.0[layout::PHI];
    let sin_theta = |leg: Leg| (orbit.0[layout::alpha(leg.index())] + phi).sin();
    let hind = 0.5 * (sin_theta(Leg::BL) + sin_theta(Leg::BR));
    let front = 0.5 * (sin_theta(Leg::FL) + sin_theta(Leg::FR));
    if front - hind < 0.0 {
        Suspension::Gathered
    } else {
        Suspension::Extended
    }
}

/// A leg permutation sigma acting on the layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Permutation {
    /// (BL BR): swap the hind pair.
    SwapHind,
    /// (FL FR): swap the front pair.
    SwapFront,
    /// (BL BR)(FL FR): swap left and right.
    SwapLeftRight,
    /// (BL FL)(BR FR): swap hind and front pairs.
    SwapHindFront,
}

impl Permutation {
    /// The four leg permutations, in declaration order.
    pub const ALL: [Permutation; 4] = [
        Permutation::SwapHind,
        Permutation::SwapFront,
        Permutation::SwapLeftRight,
        Permutation::SwapHindFront,
    ];

    /// The permutation in cycle notation, e.g. `"(BL,BR)(FL,FR)"`, as listed in
    /// [`Symmetries::permutations`].
    pub fn name(self) -> &'static str {
        match self {
            Permutation::SwapHind => "(BL,BR)",
            Permutation::SwapFront => "(FL,FR)",
            Permutation::SwapLeftRight => "(BL,BR)(FL,FR)",
            Permutation::SwapHindFront => "(BL,FL)(BR,FR)",
        }
    }

    /// The image of leg `leg`.
    pub fn map(self, leg: usize) -> usize {
        let (bl, fl, br, fr) = (Leg::BL.index(), Leg::FL.index(), Leg::BR.index(), Leg::FR.index());
        let pairs: &[(usize, usize)] = match self {
            Permutation::SwapHind => &[(bl, br)],
            Permutation::SwapFront => &[(fl, fr)],
            Permutation::SwapLeftRight => &[(bl, br), (fl, fr)],
            Permutation::SwapHindFront => &[(bl, fl), (br, fr)],
        };
        for &(a, b) in pairs {
            if leg == a {
                return b;
            }
            if leg == b {
                return a;
            }
        }
        leg
    }

    /// Applies the permutation to an orbit's leg data.
    pub fn apply(self, orbit: &OrbitVector) -> OrbitVector {
        let mut out = *orbit;
        for leg in 0..4 {
            let to = self.map(leg);
            for index in [layout::alpha, layout::dalpha, layout::touchdown, layout::liftoff] {
                out.0[index(to)] = orbit.0[index(leg)];
            }
        }
        out
    }

    /// Whether the orbit is unchanged by the permutation (leg states equal
    /// to 1e-8, timings within [`SYNC_TOLERANCE`]).
    pub fn holds(self, orbit: &OrbitVector) -> bool {
        let image = self.apply(orbit);
        let t = orbit.period();
        (0..4).all(|leg| {
            let states = (orbit.0[layout::alpha(leg)] - image.0[layout::alpha(leg)]).abs() <= 1e-8
                && (orbit.0[layout::dalpha(leg)] - image.0[layout::dalpha(leg)]).abs() <= 1e-8;
            let (td, lo) = orbit.stance_times(leg);
            let (td2, lo2) = image.stance_times(leg);
            states
                && circular_distance(td, td2, t) <= SYNC_TOLERANCE * t
                && circular_distance(lo, lo2, t) <= SYNC_TOLERANCE * t
        })
    }
}

/// The time-reversed image psi of an orbit: velocities negated, event
/// times t -> T - t with touchdown and liftoff swapped.
pub fn time_reversed(orbit: &OrbitVector) -> OrbitVector {
    let mut out = *orbit;
    let t = orbit.period();
    for i in [layout::DX, layout::DY, layout::DPHI] {
        out.0[i] = -orbit.0[i];
    }
    for leg in 0..4 {
        out.0[layout::dalpha(leg)] = -orbit.0[layout::dalpha(leg)];
        out.0[layout::touchdown(leg)] = t - orbit.0[layout::liftoff(leg)];
        out.0[layout::liftoff(leg)] = t - orbit.0[layout::touchdown(leg)];
    }
    out
}

/// The symmetries an orbit has.
#[derive(Clone, Debug, Serialize)]
pub struct Symmetries {
    /// Leg permutations that leave the orbit unchanged.
    pub permutations: Vec<&'static str>,
    /// Max |residual| of the time-reversed image psi under the same model.
    pub time_reversal_residual: f64,
    /// Whether psi of the orbit is an orbit of the same model (residual
    /// below 1e-9): a backward gait for free.
    pub time_reversible: bool,
}

/// Which symmetries `orbit` has under `model`.
pub fn symmetries(model: &Model, orbit: &OrbitVector) -> Symmetries {
    let permutations = Permutation::ALL
        .iter()
        .filter(|p| p.holds(orbit))
        .map(|p| p.name())
        .collect();
    let image = time_reversed(orbit);
    let time_reversal_residual = residual(model, image.as_array())
        .map(|r| max_abs(&r))
        .unwrap_or(f64::INFINITY);
    Symmetries {
        permutations,
        time_reversal_residual,
        time_reversible: time_reversal_residual < 1e-9,
    }
}

/// The linear subspaces of the layout that continuation can run in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Subspace {
    /// In-place vertical hops: dx = phi = dphi = 0, every leg vertical
    /// (alpha = dalpha = 0) and synchronised. 5 unknowns.
    Vertical,
    /// Pronking: phi = dphi = 0, all four legs equal. 8 unknowns.
    Pronking,
    /// Bounding: left = right in both pairs. 14 unknowns.
    Bounding,
    /// Front pair synchronised. 18 unknowns.
    FrontSync,
    /// Hind pair synchronised. 18 unknowns.
    HindSync,
    /// No constraint. 22 unknowns.
    Full,
}

impl Subspace {
    /// The serde name, e.g. `"front_sync"`.
    pub fn name(self) -> &'static str {
        match self {
            Subspace::Vertical => "vertical",
            Subspace::Pronking => "pronking",
            Subspace::Bounding => "bounding",
            Subspace::FrontSync => "front_sync",
            Subspace::HindSync => "hind_sync",
            Subspace::Full => "full",
        }
    }

    /// Whether `other` lies inside this subspace (every constraint of this
    /// one holds on `other`): the subspace lattice, Vertical < Pronking <
    /// Bounding < FrontSync, HindSync < Full.
    pub fn contains(self, other: Subspace) -> bool {
        use Subspace::*;
        match self {
            Full => true,
            FrontSync => matches!(other, Vertical | Pronking | Bounding | FrontSync),
            HindSync => matches!(other, Vertical | Pronking | Bounding | HindSync),
            Bounding => matches!(other, Vertical | Pronking | Bounding),
            Pronking => matches!(other, Vertical | Pronking),
            Vertical => other == Vertical,
        }
    }

    /// The leg swaps that map an orbit of this subspace to a different
    /// orbit of the same model: the left/right swaps (exact symmetries of
    /// every model, left and right legs being identical) that do not fix
    /// the subspace pointwise. Each image of a gallop has its own footfall
    /// order (e.g. transverse and rotary); the hind/front swap is not a
    /// symmetry of the model and is not among them.
    pub fn distinct_images(self) -> &'static [Permutation] {
        match self {
            Subspace::FrontSync => &[Permutation::SwapHind],
            Subspace::HindSync => &[Permutation::SwapFront],
            Subspace::Full => &[
                Permutation::SwapHind,
                Permutation::SwapFront,
                Permutation::SwapLeftRight,
            ],
            Subspace::Vertical | Subspace::Pronking | Subspace::Bounding => &[],
        }
    }

    /// The number of unknowns of an orbit in the subspace (the columns of
    /// [`Subspace::basis`]): 5, 8, 14, 18, 18 and 22.
    pub fn unknowns(self) -> usize {
        match self {
            Subspace::Vertical => 5,
            Subspace::Pronking => 8,
            Subspace::Bounding => 14,
            Subspace::FrontSync | Subspace::HindSync => 18,
            Subspace::Full => ORBIT_DIM,
        }
    }

    /// Orthonormal basis (22 x m) of the subspace.
    pub fn basis(self) -> DMatrix<f64> {
        let mut columns: Vec<Vec<(usize, f64)>> = Vec::new();
        let leg_fields = [
            layout::alpha as fn(usize) -> usize,
            layout::dalpha,
            layout::touchdown,
            layout::liftoff,
        ];
        let (bl, fl, br, fr) = (0, 1, 2, 3);
        let torso_all = [layout::DX, layout::Y, layout::DY, layout::PHI, layout::DPHI];
        match self {
            Subspace::Vertical => {
                for i in [layout::Y, layout::DY] {
                    columns.push(vec![(i, 1.0)]);
                }
                for field in [layout::touchdown, layout::liftoff] {
                    columns.push((0..4).map(|leg| (field(leg), 1.0)).collect());
                }
            }
            Subspace::Pronking => {
                for i in [layout::DX, layout::Y, layout::DY] {
                    columns.push(vec![(i, 1.0)]);
                }
                for field in leg_fields {
                    columns.push((0..4).map(|leg| (field(leg), 1.0)).collect());
                }
            }
            Subspace::Bounding | Subspace::FrontSync | Subspace::HindSync | Subspace::Full => {
                for i in torso_all {
                    columns.push(vec![(i, 1.0)]);
                }
                let hind_sync = matches!(self, Subspace::Bounding | Subspace::HindSync);
                let front_sync = matches!(self, Subspace::Bounding | Subspace::FrontSync);
                for field in leg_fields {
                    if hind_sync {
                        columns.push(vec![(field(bl), 1.0), (field(br), 1.0)]);
                    } else {
                        columns.push(vec![(field(bl), 1.0)]);
                        columns.push(vec![(field(br), 1.0)]);
                    }
                    if front_sync {
                        columns.push(vec![(field(fl), 1.0), (field(fr), 1.0)]);
                    } else {
                        columns.push(vec![(field(fl), 1.0)]);
                        columns.push(vec![(field(fr), 1.0)]);
                    }
                }
            }
        }
        columns.push(vec![(layout::PERIOD, 1.0)]);
        let mut basis = DMatrix::zeros(ORBIT_DIM, columns.len());
        for (j, col) in columns.iter().enumerate() {
            let norm = (col.len() as f64).sqrt();
            for &(i, v) in col {
                basis[(i, j)] = v / norm;
            }
        }
        basis
    }

    /// The symmetry-breaking directions (orthonormal, 22 x k) that lead
    /// from this subspace into `child` (its orthogonal complement there).
    pub(crate) fn breaking_directions(self, child: Subspace) -> DMatrix<f64> {
        let parent = self.basis();
        let child = child.basis();
        // Project the child's basis off the parent's and orthonormalise.
        let projected = &child - &parent * (parent.transpose() * &child);
        let svd = projected.svd(true, false);
        let u = svd.u.unwrap();
        let keep: Vec<usize> = (0..svd.singular_values.len())
            .filter(|&i| svd.singular_values[i] > 1e-8)
            .collect();
        let mut out = DMatrix::zeros(ORBIT_DIM, keep.len());
        for (j, &i) in keep.iter().enumerate() {
            out.set_column(j, &u.column(i));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `contains` is the inclusion of the spans of the bases.
    #[test]
    fn containment_is_the_inclusion_of_the_bases() {
        use Subspace::*;
        let all = [Vertical, Pronking, Bounding, FrontSync, HindSync, Full];
        for outer in all {
            let b = outer.basis();
            for inner in all {
                let c = inner.basis();
                let off = (&c - &b * (b.transpose() * &c)).abs().max();
                assert_eq!(
                    outer.contains(inner),
                    off < 1e-12,
                    "{outer:?} contains {inner:?}: {off}"
                );
            }
        }
    }

    /// A gait's subspace synchronises exactly the pairs the gait does.
    #[test]
    fn each_gait_scope_synchronises_the_pairs_of_the_gait() {
        for gait in Gait::ALL {
            let s = gait.scope();
            let (hind, front) = match gait {
                Gait::PF | Gait::BG | Gait::BE => (true, true),
                Gait::HG | Gait::HE => (false, true),
                Gait::FG | Gait::FE => (true, false),
                Gait::GG | Gait::GE => (false, false),
            };
            assert!(s.contains(Subspace::Bounding), "{gait}");
            assert_eq!(Subspace::HindSync.contains(s), hind, "{gait}");
            assert_eq!(Subspace::FrontSync.contains(s), front, "{gait}");
        }
    }

    #[test]
    fn bases_are_orthonormal_with_expected_sizes() {
        for (s, m) in [
            (Subspace::Vertical, 5),
            (Subspace::Pronking, 8),
            (Subspace::Bounding, 14),
            (Subspace::FrontSync, 18),
            (Subspace::HindSync, 18),
            (Subspace::Full, 22),
        ] {
            let b = s.basis();
            assert_eq!(b.ncols(), m, "{s:?}");
            assert_eq!(s.unknowns(), m, "{s:?}");
            let gram = b.transpose() * &b;
            assert!((gram - DMatrix::identity(m, m)).abs().max() < 1e-14);
        }
        assert_eq!(Subspace::Bounding.breaking_directions(Subspace::FrontSync).ncols(), 4);
        assert_eq!(Subspace::Pronking.breaking_directions(Subspace::Bounding).ncols(), 6);
    }

    #[test]
    fn gait_names_parse_and_reject_unknown() {
        for g in Gait::ALL {
            assert_eq!(g.name().parse::<Gait>().unwrap(), g);
        }
        // The codes with their meanings, in order.
        let message = "XX".parse::<Gait>().unwrap_err();
        let (pf, bg) = (message.find("PF (").unwrap(), message.find("BG (").unwrap());
        assert!(pf < bg, "{message}");
    }

    #[test]
    fn time_reversal_is_an_involution() {
        let mut o = OrbitVector::from([0.0; ORBIT_DIM]);
        for (i, v) in o.0.iter_mut().enumerate() {
            *v = 0.01 * i as f64 + 0.1;
        }
        o.0[layout::PERIOD] = 1.3;
        let back = time_reversed(&time_reversed(&o));
        assert!((back.0 - o.0).amax() < 1e-15);
    }
}
