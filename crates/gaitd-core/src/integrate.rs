//! The ODE integrator: Dormand & Prince's explicit Runge-Kutta 8(5,3)
//! ("DOP853", Hairer, Norsett & Wanner, *Solving Ordinary Differential
//! Equations I*, 2nd ed., Sec. II.10), with its 7th-order dense output.
//!
//! What the stride map needs, and why this is written here rather than taken
//! from `ode_solvers` or `diffsol`:
//! - **Fixed-endpoint pieces.** Each piece of a stride runs between two
//!   event times that are unknowns of the orbit; the integrator must land on
//!   the end time exactly, never detect an event itself.
//! - **A scalar you can differentiate through.** The state may be made of
//!   [`Dual`](crate::scalar::Dual) numbers, and so may the duration of the
//!   piece. Step sizes are chosen from real parts only, so the derivative
//!   parts are the exact derivatives of the discrete map ("internal
//!   numerical differentiation", Bock 1981), which is what Newton needs.
//! - **Dense output** on `f64` for sampling trajectories.
//!
//! A piece of duration `D` from state `y0` is integrated in the normalised
//! time `s = (t - t0) / D` in `[0, 1]`, where `dy/ds = D f(y)`; then the
//! derivative with respect to the duration flows through the same
//! arithmetic as everything else, and a zero-length piece is one step that
//! leaves the real part alone but gives `d y / d D = f(y0)` exactly.

use crate::scalar::Scalar;

/// An autonomous vector field `dy/dt = f(y)` on `D` states.
pub trait VectorField<const D: usize> {
    /// Writes `f(y)` into `dydt`, every component (the integrator hands
    /// over a buffer holding an earlier stage, not zeros).
    fn eval<S: Scalar>(&self, y: &[S; D], dydt: &mut [S; D]);
}

/// Error tolerances of the step-size control.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance (default `1e-12`).
    pub relative: f64,
    /// Absolute tolerance (default `1e-12`).
    pub absolute: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            relative: 1e-12,
            absolute: 1e-12,
        }
    }
}

/// Why an integration did not finish.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IntegrateError {
    /// A piece needed more than the step limit ([`Dop853::max_steps`], the number carried):
    /// the vector field is too stiff to integrate at the tolerances in time.
    #[error("integration needed more than {0} steps")]
    TooManySteps(usize),
    /// The step size fell below 1e-15 at normalised time `s` in [0, 1] of the piece (the
    /// number carried).
    #[error("step size underflow at s = {0}")]
    StepSizeUnderflow(f64),
    /// The state became NaN or infinite, even with a step below 1e-12 (normalised time).
    #[error("state became non-finite")]
    NonFinite,
    /// The piece's duration (the number carried) is negative or NaN.
    #[error("negative piece duration {0}")]
    NegativeDuration(f64),
}

/// Counters of the work an integration did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Steps accepted by the error control.
    pub accepted_steps: usize,
    /// Steps rejected (error estimate above 1, or a non-finite state) and retried smaller.
    pub rejected_steps: usize,
    /// Evaluations of the vector field, the dense output's extra stages included.
    pub evaluations: usize,
}

/// One accepted step's 7th-order interpolant, valid for physical times
/// `t0 ..= t0 + h`.
#[derive(Clone, Debug)]
pub struct DenseStep<const D: usize> {
    /// Physical time at the start of the step (in a stride, stride time in sqrt(l0/g)).
    pub t0: f64,
    /// Length of the step in physical time; the interpolant covers `t0 ..= t0 + h`.
    pub h: f64,
    coefficients: [[f64; D]; 8],
}

impl<const D: usize> DenseStep<D> {
    /// The interpolated state at physical time `t` (clamped to the step).
    pub fn eval(&self, t: f64) -> [f64; D] {
        let theta = if self.h > 0.0 {
            ((t - self.t0) / self.h).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let theta1 = 1.0 - theta;
        let r = &self.coefficients;
        let mut out = [0.0; D];
        for i in 0..D {
            let tail = r[4][i] + theta * (r[5][i] + theta1 * (r[6][i] + theta * r[7][i]));
            out[i] = r[0][i] + theta * (r[1][i] + theta1 * (r[2][i] + theta * (r[3][i] + theta1 * tail)));
        }
        out
    }

    /// Physical time at the end of the step, `t0 + h`.
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }
}

/// Most steps one piece of a stride may take by default.
pub const MAX_STEPS_PER_PIECE: usize = 5_000;

/// The DOP853 integrator with its settings.
#[derive(Clone, Copy, Debug)]
pub struct Dop853 {
    /// Error tolerances of the step-size control (default 1e-12 relative and absolute).
    pub tolerances: Tolerances,
    /// Most steps one piece may take.
    pub max_steps: usize,
}

impl Default for Dop853 {
    fn default() -> Self {
        Dop853 {
            tolerances: Tolerances::default(),
            // A stride of the reference model takes 10-20 steps a piece;
            // the bound keeps one stride Jacobian of a model far too stiff
            // to integrate under half a second, so that cancellation and
            // deadlines (checked between evaluations) act promptly.
            max_steps: MAX_STEPS_PER_PIECE,
        }
    }
}

/// The step size carried from piece to piece (physical time units), so that
/// each piece starts with the step the last one ended with.
#[derive(Clone, Copy, Debug)]
pub struct StepMemory {
    /// The next step size to try, in physical time (default 0.02).
    pub h: f64,
}

impl Default for StepMemory {
    fn default() -> Self {
        StepMemory { h: 0.02 }
    }
}

impl Dop853 {
    /// The integrator at these tolerances, with the default step limit
    /// ([`MAX_STEPS_PER_PIECE`]).
    pub fn new(tolerances: Tolerances) -> Self {
        Dop853 {
            tolerances,
            ..Dop853::default()
        }
    }

    /// Integrates `dy/dt = f(y)` from `y0` over `duration` and returns the
    /// end state.
    pub fn integrate<S: Scalar, F: VectorField<D>, const D: usize>(
        &self,
        field: &F,
        y0: [S; D],
        duration: S,
        memory: &mut StepMemory,
        stats: &mut Stats,
    ) -> Result<[S; D], IntegrateError> {
        run_piece(self, field, y0, duration, memory, stats, |_, _, _, _| {})
    }

    /// Like [`integrate`](Self::integrate) on `f64`, also handing every
    /// accepted step's dense output to `sink` (times relative to the start
    /// of the piece plus `t_start`).
    // The arguments are those of `integrate` plus the time origin and the
    // sink; bundling them in a struct would only rename them.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_dense<F: VectorField<D>, const D: usize>(
        &self,
        field: &F,
        y0: [f64; D],
        t_start: f64,
        duration: f64,
        memory: &mut StepMemory,
        stats: &mut Stats,
        sink: &mut dyn FnMut(DenseStep<D>),
    ) -> Result<[f64; D], IntegrateError> {
        let scale = duration;
        let mut extra_evals = 0;
        let result = run_piece(self, field, y0, duration, memory, stats, |s0, hs, k, (y, y1)| {
            let mut step = dense_step(field, scale, y, y1, k, hs);
            extra_evals += 3;
            // Convert the interpolant from normalised time to physical time.
            step.t0 = t_start + s0 * scale;
            step.h = hs * scale;
            sink(step);
        });
        stats.evaluations += extra_evals;
        result
    }
}

/// The step loop of [`Dop853`] over one piece. Compiled twice, for any
/// x86-64 and for one with AVX2 and FMA, and the second chosen at run time
/// where the processor has them (`multiversion`): the dual-number
/// arithmetic of the Jacobians vectorises four wide instead of two, about
/// a quarter off an atlas, and one binary still runs everywhere. Both
/// give the same numbers bit for bit (nothing is contracted into fused
/// multiply-adds that the code does not ask for).
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
// The arguments are those of `Dop853::integrate`, with the integrator
// first and the accepted-step callback last.
#[allow(clippy::too_many_arguments)]
fn run_piece<S: Scalar, F: VectorField<D>, const D: usize, H>(
    integrator: &Dop853,
    field: &F,
    y0: [S; D],
    duration: S,
    memory: &mut StepMemory,
    stats: &mut Stats,
    mut on_accept: H,
) -> Result<[S; D], IntegrateError>
where
    H: FnMut(f64, f64, &Stages<S, D>, (&[S; D], &[S; D])),
{
    let length = duration.re();
    if !(length >= 0.0) {
        return Err(IntegrateError::NegativeDuration(length));
    }
    let tol = integrator.tolerances;
    let mut y = y0;
    let mut stages = Stages::<S, D>::new();
    eval_scaled(field, &y, duration, &mut stages.k[0]);
    stats.evaluations += 1;

    if length == 0.0 {
        // One unit step: the real part stays, the derivative with
        // respect to the duration becomes f(y0) exactly.
        let y1 = stages.step(field, &y, duration, 1.0);
        stats.evaluations += 11;
        return Ok(y1);
    }

    let mut s = 0.0_f64;
    let mut h = memory.h / length;
    let mut last_rejected = false;
    let mut steps = 0usize;
    loop {
        if steps >= integrator.max_steps {
            return Err(IntegrateError::TooManySteps(integrator.max_steps));
        }
        let last = s + h >= 1.0 - 1e-14;
        // The step the controller wanted, before the end of the piece
        // cut it short: the next piece starts from it.
        let planned = h * length;
        if last {
            h = 1.0 - s;
        }
        if h < 1e-15 * s.abs().max(1.0) && !last {
            return Err(IntegrateError::StepSizeUnderflow(s));
        }
        let y1 = stages.step(field, &y, duration, h);
        stats.evaluations += 11;
        steps += 1;
        let err = stages.error_norm(&y, &y1, h, tol);
        if !err.is_finite() {
            if h < 1e-12 {
                return Err(IntegrateError::NonFinite);
            }
            h *= 0.25;
            last_rejected = true;
            stats.rejected_steps += 1;
            continue;
        }
        // Hairer's controller: safety 0.9, exponent 1/8, factor in [1/3, 6].
        let fac = (err.powf(0.125) / 0.9).clamp(1.0 / 6.0, 3.0);
        let mut h_new = h / fac;
        if err <= 1.0 {
            stats.accepted_steps += 1;
            // k13 = f(y1) is the next step's first stage.
            eval_scaled(field, &y1, duration, &mut stages.k[12]);
            stats.evaluations += 1;
            on_accept(s, h, &stages, (&y, &y1));
            stages.k[0] = stages.k[12];
            s += h;
            y = y1;
            if last_rejected {
                h_new = h_new.min(h);
            }
            last_rejected = false;
            if last || s >= 1.0 {
                memory.h = (h_new * length).max(planned);
                return Ok(y);
            }
            h = h_new;
        } else {
            stats.rejected_steps += 1;
            last_rejected = true;
            h = h_new;
        }
    }
}

/// `out = duration * f(y)`.
#[inline(always)]
fn eval_scaled<S: Scalar, F: VectorField<D>, const D: usize>(field: &F, y: &[S; D], duration: S, out: &mut [S; D]) {
    field.eval(y, out);
    for v in out.iter_mut() {
        *v = *v * duration;
    }
}

/// The stage derivatives of one step (in normalised time): `k[0..12]` are
/// the method's 12 stages, `k[12]` is `f(y1)`.
struct Stages<S, const D: usize> {
    k: [[S; D]; 13],
}

impl<S: Scalar, const D: usize> Stages<S, D> {
    #[inline(always)]
    fn new() -> Self {
        Stages {
            k: [[S::cst(0.0); D]; 13],
        }
    }

    /// `y + h * sum_j a[j] * k[j]` over the listed stages.
    #[inline(always)]
    fn combine(&self, y: &[S; D], h: f64, terms: &[(usize, f64)]) -> [S; D] {
        let mut out = *y;
        for &(j, a) in terms {
            let ha = h * a;
            let kj = &self.k[j];
            for i in 0..D {
                out[i] = out[i].mul_add_f64(ha, kj[i]);
            }
        }
        out
    }

    /// One DOP853 step of size `h` from `y` (stage `k[0] = f(y)` given);
    /// fills stages 2..12 and returns the 8th-order solution.
    // Inlined into each compiled version of `run_piece`.
    #[inline(always)]
    fn step<F: VectorField<D>>(&mut self, field: &F, y: &[S; D], duration: S, h: f64) -> [S; D] {
        for (stage, terms) in coefficients::A.iter().enumerate() {
            let ys = self.combine(y, h, terms);
            // Straight into its slot: a vector field writes every component.
            eval_scaled(field, &ys, duration, &mut self.k[stage + 1]);
        }
        self.combine(y, h, &coefficients::B)
    }

    /// Hairer's combined 5th/3rd-order error estimate, scaled by the
    /// tolerances (accept when `<= 1`). Real parts only.
    #[inline(always)]
    fn error_norm(&self, y: &[S; D], y1: &[S; D], h: f64, tol: Tolerances) -> f64 {
        let mut err5 = 0.0;
        let mut err3 = 0.0;
        for i in 0..D {
            let sk = tol.absolute + tol.relative * y[i].re().abs().max(y1[i].re().abs());
            let mut e5 = 0.0;
            for &(j, c) in coefficients::E5.iter() {
                e5 += c * self.k[j][i].re();
            }
            let mut e3 = 0.0;
            for &(j, c) in coefficients::B.iter() {
                e3 += c * self.k[j][i].re();
            }
            for &(j, c) in coefficients::BHH.iter() {
                e3 -= c * self.k[j][i].re();
            }
            err5 += (e5 / sk).powi(2);
            err3 += (e3 / sk).powi(2);
        }
        let mut deno = err5 + 0.01 * err3;
        if deno <= 0.0 {
            deno = 1.0;
        }
        h.abs() * err5 * (1.0 / (D as f64 * deno)).sqrt()
    }
}

/// Builds the dense-output interpolant of an accepted step (normalised
/// time; the caller converts). Uses three extra evaluations.
fn dense_step<F: VectorField<D>, const D: usize>(
    field: &F,
    duration: f64,
    y: &[f64; D],
    y1: &[f64; D],
    stages: &Stages<f64, D>,
    h: f64,
) -> DenseStep<D> {
    use coefficients::*;
    let k = &stages.k;
    let mut r = [[0.0; D]; 8];
    for i in 0..D {
        let ydiff = y1[i] - y[i];
        let bspl = h * k[0][i] - ydiff;
        r[0][i] = y[i];
        r[1][i] = ydiff;
        r[2][i] = bspl;
        r[3][i] = ydiff - h * k[12][i] - bspl;
        for (row, d) in DENSE_MAIN.iter().enumerate() {
            r[4 + row][i] = d.iter().map(|&(j, c)| c * k[j][i]).sum();
        }
    }
    // Three extra stages k14..k16 (indices 13..15 here).
    let mut extra = [[0.0; D]; 3];
    for (e, terms) in DENSE_STAGES.iter().enumerate() {
        let mut ys = *y;
        for &(j, a) in terms.iter() {
            let kj = if j < 13 { &k[j] } else { &extra[j - 13] };
            for i in 0..D {
                ys[i] += h * a * kj[i];
            }
        }
        let mut out = [0.0; D];
        eval_scaled(field, &ys, duration, &mut out);
        extra[e] = out;
    }
    for i in 0..D {
        for (row, d) in DENSE_EXTRA.iter().enumerate() {
            let add: f64 = d[0] * k[12][i] + d[1] * extra[0][i] + d[2] * extra[1][i] + d[3] * extra[2][i];
            r[4 + row][i] = h * (r[4 + row][i] + add);
        }
    }
    DenseStep {
        t0: 0.0,
        h,
        coefficients: r,
    }
}

/// The DOP853 tableau (Hairer's `dop853.f`), stages numbered from 0.
#[allow(clippy::excessive_precision)]
mod coefficients {
    /// Stage rows 2..12 as (stage index, coefficient) lists.
    pub const A: [&[(usize, f64)]; 11] = [
        &[(0, 5.26001519587677318785587544488e-2)],
        &[
            (0, 1.97250569845378994544595329183e-2),
            (1, 5.91751709536136983633785987549e-2),
        ],
        &[
            (0, 2.95875854768068491816892993775e-2),
            (2, 8.87627564304205475450678981324e-2),
        ],
        &[
            (0, 2.41365134159266685502369798665e-1),
            (2, -8.84549479328286085344864962717e-1),
            (3, 9.24834003261792003115737966543e-1),
        ],
        &[
            (0, 3.7037037037037037037037037037e-2),
            (3, 1.70828608729473871279604482173e-1),
            (4, 1.25467687566822425016691814123e-1),
        ],
        &[
            (0, 3.7109375e-2),
            (3, 1.70252211019544039314978060272e-1),
            (4, 6.02165389804559606850219397283e-2),
            (5, -1.7578125e-2),
        ],
        &[
            (0, 3.70920001185047927108779319836e-2),
            (3, 1.70383925712239993810214054705e-1),
            (4, 1.07262030446373284651809199168e-1),
            (5, -1.53194377486244017527936158236e-2),
            (6, 8.27378916381402288758473766002e-3),
        ],
        &[
            (0, 6.24110958716075717114429577812e-1),
            (3, -3.36089262944694129406857109825),
            (4, -8.68219346841726006818189891453e-1),
            (5, 2.75920996994467083049415600797e1),
            (6, 2.01540675504778934086186788979e1),
            (7, -4.34898841810699588477366255144e1),
        ],
        &[
            (0, 4.77662536438264365890433908527e-1),
            (3, -2.48811461997166764192642586468),
            (4, -5.90290826836842996371446475743e-1),
            (5, 2.12300514481811942347288949897e1),
            (6, 1.52792336328824235832596922938e1),
            (7, -3.32882109689848629194453265587e1),
            (8, -2.03312017085086261358222928593e-2),
        ],
        &[
            (0, -9.3714243008598732571704021658e-1),
            (3, 5.18637242884406370830023853209),
            (4, 1.09143734899672957818500254654),
            (5, -8.14978701074692612513997267357),
            (6, -1.85200656599969598641566180701e1),
            (7, 2.27394870993505042818970056734e1),
            (8, 2.49360555267965238987089396762),
            (9, -3.0467644718982195003823669022),
        ],
        &[
            (0, 2.27331014751653820792359768449),
            (3, -1.05344954667372501984066689879e1),
            (4, -2.00087205822486249909675718444),
            (5, -1.79589318631187989172765950534e1),
            (6, 2.79488845294199600508499808837e1),
            (7, -2.85899827713502369474065508674),
            (8, -8.87285693353062954433549289258),
            (9, 1.23605671757943030647266201528e1),
            (10, 6.43392746015763530355970484046e-1),
        ],
    ];

    /// Weights of the 8th-order solution.
    pub const B: [(usize, f64); 8] = [
        (0, 5.42937341165687622380535766363e-2),
        (5, 4.45031289275240888144113950566),
        (6, 1.89151789931450038304281599044),
        (7, -5.8012039600105847814672114227),
        (8, 3.1116436695781989440891606237e-1),
        (9, -1.52160949662516078556178806805e-1),
        (10, 2.01365400804030348374776537501e-1),
        (11, 4.47106157277725905176885569043e-2),
    ];

    /// The 3rd-order embedded weights (error = B - BHH).
    pub const BHH: [(usize, f64); 3] = [
        (0, 0.244094488188976377952755905512),
        (8, 0.733846688281611857341361741547),
        (11, 0.220588235294117647058823529412e-1),
    ];

    /// The 5th-order error estimator.
    pub const E5: [(usize, f64); 8] = [
        (0, 0.1312004499419488073250102996e-1),
        (5, -0.1225156446376204440720569753e1),
        (6, -0.4957589496572501915214079952),
        (7, 0.1664377182454986536961530415e1),
        (8, -0.3503288487499736816886487290),
        (9, 0.3341791187130174790297318841),
        (10, 0.8192320648511571246570742613e-1),
        (11, -0.2235530786388629525884427845e-1),
    ];

    /// The extra stages of the dense output (indices 13.. are the extra
    /// stages themselves, 12 is f(y1)).
    pub const DENSE_STAGES: [&[(usize, f64)]; 3] = [
        &[
            (0, 5.61675022830479523392909219681e-2),
            (6, 2.53500210216624811088794765333e-1),
            (7, -2.46239037470802489917441475441e-1),
            (8, -1.24191423263816360469010140626e-1),
            (9, 1.5329179827876569731206322685e-1),
            (10, 8.20105229563468988491666602057e-3),
            (11, 7.56789766054569976138603589584e-3),
            (12, -8.298e-3),
        ],
        &[
            (0, 3.18346481635021405060768473261e-2),
            (5, 2.83009096723667755288322961402e-2),
            (6, 5.35419883074385676223797384372e-2),
            (7, -5.49237485713909884646569340306e-2),
            (10, -1.08347328697249322858509316994e-4),
            (11, 3.82571090835658412954920192323e-4),
            (12, -3.40465008687404560802977114492e-4),
            (13, 1.41312443674632500278074618366e-1),
        ],
        &[
            (0, -4.28896301583791923408573538692e-1),
            (5, -4.69762141536116384314449447206),
            (6, 7.68342119606259904184240953878),
            (7, 4.06898981839711007970213554331),
            (8, 3.56727187455281109270669543021e-1),
            (12, -1.39902416515901462129418009734e-3),
            (13, 2.9475147891527723389556272149),
            (14, -9.15095847217987001081870187138),
        ],
    ];

    /// Dense-output rows 5..8 on the main stages.
    pub const DENSE_MAIN: [[(usize, f64); 8]; 4] = [
        [
            (0, -0.84289382761090128651353491142e1),
            (5, 0.56671495351937776962531783590),
            (6, -0.30689499459498916912797304727e1),
            (7, 0.23846676565120698287728149680e1),
            (8, 0.21170345824450282767155149946e1),
            (9, -0.87139158377797299206789907490),
            (10, 0.22404374302607882758541771650e1),
            (11, 0.63157877876946881815570249290),
        ],
        [
            (0, 0.10427508642579134603413151009e2),
            (5, 0.24228349177525818288430175319e3),
            (6, 0.16520045171727028198505394887e3),
            (7, -0.37454675472269020279518312152e3),
            (8, -0.22113666853125306036270938578e2),
            (9, 0.77334326684722638389603898808e1),
            (10, -0.30674084731089398182061213626e2),
            (11, -0.93321305264302278729567221706e1),
        ],
        [
            (0, 0.19985053242002433820987653617e2),
            (5, -0.38703730874935176555105901742e3),
            (6, -0.18917813819516756882830838328e3),
            (7, 0.52780815920542364900561016686e3),
            (8, -0.11573902539959630126141871134e2),
            (9, 0.68812326946963000169666922661e1),
            (10, -0.10006050966910838403183860980e1),
            (11, 0.77771377980534432092869265740),
        ],
        [
            (0, -0.25693933462703749003312586129e2),
            (5, -0.15418974869023643374053993627e3),
            (6, -0.23152937917604549567536039109e3),
            (7, 0.35763911791061412378285349910e3),
            (8, 0.93405324183624310003907691704e2),
            (9, -0.37458323136451633156875139351e2),
            (10, 0.10409964950896230045147246184e3),
            (11, 0.29840293426660503123344363579e2),
        ],
    ];

    /// Dense-output rows 5..8 on k13 (= f(y1)), k14, k15, k16.
    pub const DENSE_EXTRA: [[f64; 4]; 4] = [
        [
            -0.88990336451333310820698117400e-1,
            0.18148505520854727256656404962e2,
            -0.91946323924783554000451984436e1,
            -0.44360363875948939664310572000e1,
        ],
        [
            0.15697238121770843886131091075e2,
            -0.31139403219565177677282850411e2,
            -0.93529243588444783865713862664e1,
            0.35816841486394083752465898540e2,
        ],
        [
            -0.27782057523535084065932004339e1,
            -0.60196695231264120758267380846e2,
            0.84320405506677161018159903784e2,
            0.11992291136182789328035130030e2,
        ],
        [
            -0.43533456590011143754432175058e2,
            0.96324553959188282948394950600e2,
            -0.39177261675615439165231486172e2,
            -0.14972683625798562581422125276e3,
        ],
    ];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scalar::Dual;

    /// The harmonic oscillator x'' = -w^2 x, closed form x = cos(w t).
    struct Oscillator {
        omega: f64,
    }

    impl VectorField<2> for Oscillator {
        fn eval<S: Scalar>(&self, y: &[S; 2], dydt: &mut [S; 2]) {
            dydt[0] = y[1];
            dydt[1] = y[0] * (-self.omega * self.omega);
        }
    }

    /// A nonlinear scalar ODE y' = y^2, closed form y = y0 / (1 - y0 t).
    struct Blowup;

    impl VectorField<1> for Blowup {
        fn eval<S: Scalar>(&self, y: &[S; 1], dydt: &mut [S; 1]) {
            dydt[0] = y[0] * y[0];
        }
    }

    #[test]
    fn oscillator_matches_closed_form_to_tolerance() {
        let osc = Oscillator { omega: 3.0 };
        let solver = Dop853::default();
        let mut stats = Stats::default();
        let t_end = 7.3;
        let y = solver
            .integrate(&osc, [1.0, 0.0], t_end, &mut StepMemory::default(), &mut stats)
            .unwrap();
        let exact = [(3.0 * t_end).cos(), -3.0 * (3.0 * t_end).sin()];
        assert!((y[0] - exact[0]).abs() < 1e-10, "{:e}", y[0] - exact[0]);
        assert!((y[1] - exact[1]).abs() < 3e-10, "{:e}", y[1] - exact[1]);
        assert!(stats.accepted_steps > 10);
    }

    #[test]
    fn nonlinear_ode_matches_closed_form() {
        let solver = Dop853::default();
        let mut stats = Stats::default();
        let y = solver
            .integrate(&Blowup, [0.5], 1.5, &mut StepMemory::default(), &mut stats)
            .unwrap();
        let exact = 0.5 / (1.0 - 0.5 * 1.5);
        assert!((y[0] - exact).abs() < 1e-11 * exact, "{:e}", y[0] - exact);
    }

    #[test]
    fn dual_derivatives_match_closed_form_sensitivities() {
        // x(t) = x0 cos(wt) + v0/w sin(wt); derivatives w.r.t. x0, v0 and t.
        let osc = Oscillator { omega: 2.0 };
        let solver = Dop853::default();
        let y0 = [Dual::<3>::variable(0.4, 0), Dual::<3>::variable(-0.3, 1)];
        let t = Dual::<3>::variable(2.1, 2);
        let y = solver
            .integrate(&osc, y0, t, &mut StepMemory::default(), &mut Stats::default())
            .unwrap();
        let (s, c) = (4.2_f64).sin_cos();
        let x = 0.4 * c - 0.3 / 2.0 * s;
        let v = -0.4 * 2.0 * s - 0.3 * c;
        assert!((y[0].re - x).abs() < 1e-11);
        assert!((y[0].eps[0] - c).abs() < 1e-10);
        assert!((y[0].eps[1] - s / 2.0).abs() < 1e-10);
        assert!((y[0].eps[2] - v).abs() < 1e-10);
    }

    #[test]
    fn zero_length_piece_gives_vector_field_as_time_derivative() {
        let osc = Oscillator { omega: 2.0 };
        let y0 = [Dual::<1>::cst(0.4), Dual::<1>::cst(-0.3)];
        let t = Dual::<1>::variable(0.0, 0);
        let y = Dop853::default()
            .integrate(&osc, y0, t, &mut StepMemory::default(), &mut Stats::default())
            .unwrap();
        assert_eq!(y[0].re, 0.4);
        assert!((y[0].eps[0] - -0.3).abs() < 1e-13);
        assert!((y[1].eps[0] - -1.6).abs() < 1e-13);
    }

    #[test]
    fn dense_output_matches_closed_form_between_steps() {
        let osc = Oscillator { omega: 3.0 };
        let mut steps = Vec::new();
        Dop853::default()
            .integrate_dense(
                &osc,
                [1.0, 0.0],
                0.5,
                4.0,
                &mut StepMemory::default(),
                &mut Stats::default(),
                &mut |s| steps.push(s),
            )
            .unwrap();
        assert!((steps.last().unwrap().t1() - 4.5).abs() < 1e-12);
        let mut worst: f64 = 0.0;
        for step in &steps {
            for j in 0..=10 {
                let t = step.t0 + step.h * j as f64 / 10.0;
                let y = step.eval(t);
                worst = worst.max((y[0] - (3.0 * (t - 0.5)).cos()).abs());
            }
        }
        assert!(worst < 1e-10, "dense output error {worst:e}");
    }
}
