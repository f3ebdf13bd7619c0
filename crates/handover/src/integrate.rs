//! Embedded Runge–Kutta pairs on fixed-size vectors (Hairer, Nørsett & Wanner, *Solving ODEs I*,
//! §II.4–II.6, II.10): the 5(4) pair of Dormand and Prince with its 4th-order continuous
//! extension, six evaluations a step; their 8(5,3) pair "DOP853", twelve evaluations a step,
//! whose 7th-order continuous extension takes three more, made only for a step whose dense output
//! is read ([`dop853_dense_into`]); and a seven-stage 5(4) pair of extended stability, stable on
//! the negative real axis to h λ = −8.75 against the Dormand–Prince pair's −3.31
//! ([`extended54_step_into`]). The 8(5,3) pair is the cheaper where accuracy bounds the step, the
//! pair of extended stability where the stability of stiff, well-damped modes does (a grasp held
//! at rest), the Dormand–Prince 5(4) pair in between (the simulation chooses between them step
//! by step).
//!
//! Only the single step lives here: the simulation loop decides acceptance, step size, event
//! location on the dense output, and projection onto the constraints between steps. It is written
//! here rather than taken from a general ODE crate because a hand-over changes its vector field
//! at every contact-mode or phase event, jumps its velocities at impacts and is projected onto
//! its constraints after each step; a solver that owns its loop would be re-initialised at every
//! one of these, and the fixed-size storage keeps each step free of heap allocation.

use nalgebra::SVector;

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Error tolerances of the step: a component's error is scaled by atol_k + rtol·max(|y0_k|, |y1_k|).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance<const N: usize> {
    /// Relative tolerance [-].
    pub relative: f64,
    /// Absolute tolerance per component (in that component's unit).
    pub absolute: SVector<f64, N>,
}

impl<const N: usize> Tolerance<N> {
    /// The scale of component k's error over a step from y0 to y1:
    /// atol_k + rtol·max(|y0_k|, |y1_k|).
    #[inline(always)]
    pub fn scale(&self, k: usize, y0: &SVector<f64, N>, y1: &SVector<f64, N>) -> f64 {
        self.absolute[k] + self.relative * y0[k].abs().max(y1[k].abs())
    }
}

/// The Runge–Kutta pair a step is taken with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Dormand–Prince 5(4), six evaluations a step ([`dopri5_step_into`]).
    DormandPrince54,
    /// Dormand–Prince 8(5,3), twelve evaluations a step ([`dop853_step_into`]).
    Dop853,
    /// The seven-stage 5(4) pair of extended stability, seven evaluations a step
    /// ([`extended54_step_into`]).
    Extended54,
}

impl Method {
    /// Evaluations of the vector field in one step (the first stage is the step before's last).
    pub const fn evaluations(self) -> u64 {
        match self {
            Method::DormandPrince54 => 6,
            Method::Dop853 => 12,
            Method::Extended54 => 7,
        }
    }

    /// The factor of the next step size after a step with scaled error `error`.
    pub fn step_factor(self, error: f64) -> f64 {
        match self {
            Method::DormandPrince54 => step_factor(error),
            Method::Dop853 => dop853_step_factor(error),
            Method::Extended54 => step_factor(error),
        }
    }
}

/// Which continuous extension a step's dense output holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dense {
    /// The 5(4) pair's, of 4th order.
    Fourth,
    /// The cubic Hermite interpolant of the step's ends (its values and derivatives there), of 3rd
    /// order: the 8(5,3) pair's before its three extra stages, until [`dop853_dense_into`] makes
    /// it [`Dense::Seventh`], and the pair of extended stability's when no previous step is given
    /// ([`extended54_step_into`]: after a change of the vector field, and the coasting fingers'
    /// first step after each fresh start).
    Hermite,
    /// The 8(5,3) pair's, of 7th order.
    Seventh,
    /// The quintic Hermite interpolant of the step's ends and the previous step's start (values
    /// and derivatives at the three instants), of 5th order: the pair of extended stability's
    /// when the previous step lies on the same solution.
    ThreePoint,
}

/// One attempted step from (t0, y0) of size h, with its error estimate and dense output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<const N: usize> {
    /// Start of the step [s].
    pub t0: f64,
    /// Step size [s].
    pub h: f64,
    /// State at the end of the step (5th order).
    pub y1: SVector<f64, N>,
    /// Derivative at the end of the step (first stage of the next one: FSAL).
    pub dy1: SVector<f64, N>,
    /// Scaled RMS error estimate: ≤ 1 means the step meets the tolerance.
    pub error: f64,
    /// Which continuous extension `dense` holds.
    pub dense_output: Dense,
    /// y0 and the coefficients of the continuous extension in s = (t − t0)/h (the first five for
    /// [`Dense::Fourth`]).
    dense: [SVector<f64, N>; 8],
}

impl<const N: usize> Step<N> {
    /// A step with every field zero, to be written by [`dopri5_step_into`].
    pub fn zeroed() -> Self {
        Step {
            t0: 0.0,
            h: 0.0,
            y1: SVector::zeros(),
            dy1: SVector::zeros(),
            error: 0.0,
            dense_output: Dense::Fourth,
            dense: [SVector::zeros(); 8],
        }
    }

    /// The dense-output state at time `t` within the step (of the order of [`Self::dense_output`]).
    pub fn interpolate(&self, t: f64) -> SVector<f64, N> {
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        let d = &self.dense;
        match self.dense_output {
            Dense::Fourth => d[0] + (d[1] + (d[2] + (d[3] + d[4] * s1) * s) * s1) * s,
            Dense::Hermite | Dense::Seventh | Dense::ThreePoint => {
                let high = d[5] + (d[6] + d[7] * s) * s1;
                d[0] + (d[1] + (d[2] + (d[3] + (d[4] + high * s) * s1) * s) * s1) * s
            }
        }
    }

    /// End of the step [s].
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }
}

/// Attempts one Dormand–Prince step. `f(t, y)` is the vector field; `dy0` is f(t0, y0) (the
/// previous step's `dy1`).
pub fn dopri5_step<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    t0: f64,
    y0: &SVector<f64, N>,
    dy0: &SVector<f64, N>,
    h: f64,
    tol: &Tolerance<N>,
) -> Result<Step<N>, E> {
    let mut step = Step::zeroed();
    let mut g = |t: f64, y: &SVector<f64, N>, dy: &mut SVector<f64, N>| -> Result<(), E> {
        *dy = f(t, y)?;
        Ok(())
    };
    dopri5_step_into(&mut g, t0, y0, dy0, h, tol, &mut step)?;
    Ok(step)
}

/// [`dopri5_step`] with a vector field `f(t, y, ẏ)` that writes ẏ in place, written into `step`
/// (no copies of the stages or of the step).
pub fn dopri5_step_into<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>, &mut SVector<f64, N>) -> Result<(), E>,
    t0: f64,
    y0: &SVector<f64, N>,
    dy0: &SVector<f64, N>,
    h: f64,
    tol: &Tolerance<N>,
    step: &mut Step<N>,
) -> Result<(), E> {
    let k1 = dy0;
    let mut k2 = SVector::zeros();
    let mut k3 = SVector::zeros();
    let mut k4 = SVector::zeros();
    let mut k5 = SVector::zeros();
    let mut k6 = SVector::zeros();
    // Each stage's point written component by component into one buffer (the sums in the
    // order of the formulas: the same bits as the vector expressions, without their
    // temporaries).
    let mut y = SVector::<f64, N>::zeros();
    let hk = h * A21;
    for j in 0..N {
        y[j] = y0[j] + k1[j] * hk;
    }
    f(t0 + C2 * h, &y, &mut k2)?;
    for j in 0..N {
        y[j] = y0[j] + (k1[j] * A31 + k2[j] * A32) * h;
    }
    f(t0 + C3 * h, &y, &mut k3)?;
    for j in 0..N {
        y[j] = y0[j] + (k1[j] * A41 + k2[j] * A42 + k3[j] * A43) * h;
    }
    f(t0 + C4 * h, &y, &mut k4)?;
    for j in 0..N {
        y[j] = y0[j] + (k1[j] * A51 + k2[j] * A52 + k3[j] * A53 + k4[j] * A54) * h;
    }
    f(t0 + C5 * h, &y, &mut k5)?;
    for j in 0..N {
        y[j] = y0[j] + (k1[j] * A61 + k2[j] * A62 + k3[j] * A63 + k4[j] * A64 + k5[j] * A65) * h;
    }
    f(t0 + h, &y, &mut k6)?;
    for j in 0..N {
        step.y1[j] =
            y0[j] + (k1[j] * A71 + k3[j] * A73 + k4[j] * A74 + k5[j] * A75 + k6[j] * A76) * h;
    }
    f(t0 + h, &step.y1, &mut step.dy1)?;
    let (y1, k7) = (&step.y1, &step.dy1);
    let mut err = SVector::<f64, N>::zeros();
    for j in 0..N {
        err[j] = (k1[j] * E1 + k3[j] * E3 + k4[j] * E4 + k5[j] * E5 + k6[j] * E6 + k7[j] * E7) * h;
    }
    let mut sum = 0.0;
    for k in 0..N {
        let sc = tol.scale(k, y0, y1);
        let e = err[k] / sc;
        sum += e * e;
    }
    let error = (sum / N as f64).sqrt();
    let d = &mut step.dense;
    d[0] = *y0;
    for j in 0..N {
        let r2 = y1[j] - y0[j];
        let r3 = k1[j] * h - r2;
        d[1][j] = r2;
        d[2][j] = r3;
        d[3][j] = r2 - k7[j] * h - r3;
        d[4][j] = (k1[j] * D1 + k3[j] * D3 + k4[j] * D4 + k5[j] * D5 + k6[j] * D6 + k7[j] * D7) * h;
    }
    step.dense_output = Dense::Fourth;
    finish(step, t0, h, error);
    Ok(())
}

/// Stages of the pair of extended stability ([`extended54_step_into`]).
const EXTENDED_STAGES: usize = 7;

// The pair of extended stability: seven stages of order 5 and an embedded 4th-order solution
// that takes the stage at the step's end (FSAL). Its coefficients were found numerically (to
// round-off) as a solution of the 17 order conditions of order 5 whose stability polynomial is
// Σ_{k≤5} z^k/k! + z⁶/1018.42 + z⁷/22137.2: the seven-stage polynomial of order 5 with the
// longest interval of the negative real axis, [−8.75, 0] (the 5(4) pair's is [−3.31, 0]), within
// which |R| ≤ 0.9 beyond z = −1; with the eight-stage order-4 system singular, so that an
// embedded 4th-order solution other than the 5th-order one exists; and among the solutions
// found, the smallest 6th-order error coefficients (2-norm 5.1e-3). The embedded solution is
// scaled so that its 5th-order error coefficients have the norm of the Dormand–Prince pair's
// (1.38e-3). The tests hold the order of the step and of its estimate, and the stability
// interval.
const EXTENDED_A: [[f64; EXTENDED_STAGES]; EXTENDED_STAGES] = [
    [0.0; EXTENDED_STAGES],
    [0.23615706656098384, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [
        0.1162745941439122,
        0.1351569185149044,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.14072077989139348,
        -3.164768809375552,
        4.037620742345878,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.28525146420231534,
        -7.446079479565664,
        8.649273062883545,
        -0.015448522103921307,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.7120987861209663,
        -8.47562949435782,
        10.50343185980743,
        -1.5158032784581639,
        0.6233851747610877,
        0.0,
        0.0,
    ],
    [
        -0.05660373343261112,
        -1.7753594073891965,
        2.5792653148143367,
        0.35818360182506814,
        0.10709975708311434,
        -0.212585532900747,
        0.0,
    ],
];
/// The nodes c_i, the rows' sums (summed in order from zero, as an iterator's `sum` would).
const EXTENDED_C: [f64; EXTENDED_STAGES] = {
    let mut c = [0.0; EXTENDED_STAGES];
    let mut i = 0;
    while i < EXTENDED_STAGES {
        let mut j = 0;
        while j < EXTENDED_STAGES {
            c[i] += EXTENDED_A[i][j];
            j += 1;
        }
        i += 1;
    }
    c
};
/// The 5th-order weights.
const EXTENDED_B: [f64; EXTENDED_STAGES] = [
    0.06430855701813418,
    0.0011647736429004176,
    0.4433619769054483,
    0.5984950121565826,
    -0.215431345734968,
    -0.06311146533326865,
    0.17121249134517125,
];
/// The 5th-order weights less the embedded 4th-order ones, the last for f(t0 + h, y1).
const EXTENDED_E: [f64; EXTENDED_STAGES + 1] = [
    -0.0026043340724099945,
    -0.000684391557504668,
    0.011367557610561796,
    -0.007661096728188266,
    0.019175151047728572,
    -0.009016288504910056,
    -0.023345598658769284,
    0.012769000863491876,
];

/// The start of the step before, on the same solution: its instant, state and derivative, from
/// which the pair of extended stability's dense output is interpolated ([`Dense::ThreePoint`]).
pub type Previous<'a, const N: usize> = (f64, &'a SVector<f64, N>, &'a SVector<f64, N>);

/// Attempts one step of the 5(4) pair of extended stability: seven evaluations, stable on the
/// negative real axis to h λ = −8.75 (the Dormand–Prince pair to −3.31), so that where stiff,
/// well-damped modes and not accuracy bound the step it takes steps more than twice as long for
/// one more evaluation; its error constants are larger. Its dense output is the quintic Hermite
/// interpolant of the step's ends and of `previous`, the start of the step before on the same
/// solution ([`Dense::ThreePoint`], of 5th order), or without it the cubic Hermite one of the
/// ends ([`Dense::Hermite`], of 3rd order). `dy0` is f(t0, y0) (the previous step's `dy1`).
#[allow(clippy::too_many_arguments)]
pub fn extended54_step_into<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>, &mut SVector<f64, N>) -> Result<(), E>,
    t0: f64,
    y0: &SVector<f64, N>,
    dy0: &SVector<f64, N>,
    h: f64,
    previous: Option<Previous<N>>,
    tol: &Tolerance<N>,
    step: &mut Step<N>,
) -> Result<(), E> {
    let mut k = [SVector::<f64, N>::zeros(); EXTENDED_STAGES];
    k[0].copy_from(dy0);
    let mut y = SVector::<f64, N>::zeros();
    // Each component's sum over the stages in stage order, the stages outermost so that the
    // components are summed side by side.
    let mut sum = SVector::<f64, N>::zeros();
    for i in 1..EXTENDED_STAGES {
        let a = &EXTENDED_A[i];
        sum.fill(0.0);
        for (km, a) in k.iter().zip(a).take(i) {
            for j in 0..N {
                sum[j] += km[j] * a;
            }
        }
        for j in 0..N {
            y[j] = y0[j] + sum[j] * h;
        }
        f(t0 + EXTENDED_C[i] * h, &y, &mut k[i])?;
    }
    sum.fill(0.0);
    for (km, b) in k.iter().zip(EXTENDED_B) {
        for j in 0..N {
            sum[j] += km[j] * b;
        }
    }
    for j in 0..N {
        step.y1[j] = y0[j] + sum[j] * h;
    }
    f(t0 + h, &step.y1, &mut step.dy1)?;
    let (y1, k_end) = (&step.y1, &step.dy1);
    let mut err = k_end * EXTENDED_E[EXTENDED_STAGES];
    for (km, e) in k.iter().zip(EXTENDED_E) {
        for q in 0..N {
            err[q] += km[q] * e;
        }
    }
    let mut sum = 0.0;
    for q in 0..N {
        let e = err[q] * h / tol.scale(q, y0, y1);
        sum += e * e;
    }
    let error = (sum / N as f64).sqrt();
    hermite_into(step, y0, dy0, h);
    let d = &mut step.dense;
    if let Some((t_before, y_before, dy_before)) = previous {
        // P(s) = H(s) + w(s) (d4 + d5 s), w = s² (1 − s)², s = (t − t0)/h: the cubic Hermite
        // interpolant H of the ends corrected, with the ends untouched, to the value and the
        // derivative at s = −r, the previous step's start.
        let r = (t0 - t_before) / h;
        if r > 0.0 && r.is_finite() {
            let s = -r;
            let s1 = 1.0 - s;
            let w = s * s * s1 * s1;
            let dw = 2.0 * s * s1 * (s1 - s);
            // [w, w s; w', w' s + w] (d4, d5) = (y − H, h y' − H').
            let (m00, m01, m10, m11) = (w, w * s, dw, dw * s + w);
            let det = m00 * m11 - m01 * m10;
            if det.abs() > 0.0 && det.is_finite() {
                for j in 0..N {
                    let (c1, c2, c3) = (d[1][j], d[2][j], d[3][j]);
                    // H = y0 + c1 s + c2 s s1 + c3 s² s1, and its derivative in s.
                    let value = y0[j] + s * (c1 + s1 * (c2 + c3 * s));
                    let slope = c1 + c2 * (s1 - s) + c3 * s * (2.0 * s1 - s);
                    let (u, v) = (y_before[j] - value, dy_before[j] * h - slope);
                    d[4][j] = (u * m11 - v * m01) / det;
                    d[5][j] = (v * m00 - u * m10) / det;
                }
                step.dense_output = Dense::ThreePoint;
            }
        }
    }
    finish(step, t0, h, error);
    Ok(())
}

/// The cubic Hermite interpolant of the step from (y0, ẏ0) to (`step.y1`, `step.dy1`) into
/// `step`'s dense output ([`Dense::Hermite`]).
fn hermite_into<const N: usize>(
    step: &mut Step<N>,
    y0: &SVector<f64, N>,
    dy0: &SVector<f64, N>,
    h: f64,
) {
    let delta = step.y1 - y0;
    let d = &mut step.dense;
    d[0] = *y0;
    d[1] = delta;
    d[2] = dy0 * h - delta;
    d[3] = delta * 2.0 - (dy0 + step.dy1) * h;
    for term in &mut d[4..] {
        *term = SVector::zeros();
    }
    step.dense_output = Dense::Hermite;
}

/// The step's start, size and scaled error (infinite when not finite: the step is rejected).
fn finish<const N: usize>(step: &mut Step<N>, t0: f64, h: f64, error: f64) {
    step.t0 = t0;
    step.h = h;
    step.error = if error.is_finite() {
        error
    } else {
        f64::INFINITY
    };
}

/// The stage derivatives of a DOP853 step, kept for its dense output: k_1 … k_12, f(t0 + h, y1)
/// and the continuous extension's three stages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dop853Stages<const N: usize> {
    k: [SVector<f64, N>; 16],
}

impl<const N: usize> Dop853Stages<N> {
    /// Every stage zero.
    pub fn zeroed() -> Self {
        Dop853Stages {
            k: [SVector::zeros(); 16],
        }
    }
}

/// The DOP853 coefficients (Hairer's `dop853.f`; Hairer, Nørsett & Wanner §II.10), 0-based:
/// stage i evaluates at t0 + c_i h, y0 + h Σ_j a_ij k_j.
#[allow(clippy::excessive_precision)]
mod dop853 {
    /// Nodes c_i of the sixteen stages (twelve of the step, the step's end, three of the dense
    /// output).
    pub(super) const C: [f64; 16] = [
        0.0,
        0.526001519587677318785587544488e-01,
        0.789002279381515978178381316732e-01,
        0.118350341907227396726757197510,
        0.281649658092772603273242802490,
        0.333333333333333333333333333333,
        0.25,
        0.307692307692307692307692307692,
        0.651282051282051282051282051282,
        0.6,
        0.857142857142857142857142857142,
        1.0,
        1.0,
        0.1,
        0.2,
        0.777777777777777777777777777778,
    ];
    /// Rows a_ij of the stages (their nonzero entries, as (j, a_ij)); row 12 is the solution's
    /// weights b_j.
    pub(super) const A: [&[(usize, f64)]; 16] = [
        &[],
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
        &[
            (0, 5.42937341165687622380535766363e-2),
            (5, 4.45031289275240888144113950566),
            (6, 1.89151789931450038304281599044),
            (7, -5.8012039600105847814672114227),
            (8, 3.1116436695781989440891606237e-1),
            (9, -1.52160949662516078556178806805e-1),
            (10, 2.01365400804030348374776537501e-1),
            (11, 4.47106157277725905176885569043e-2),
        ],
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
    /// Weights of the 5th-order error estimator (Hairer's ER).
    pub(super) const E5: &[(usize, f64)] = &[
        (0, 0.1312004499419488073250102996e-01),
        (5, -0.1225156446376204440720569753e+01),
        (6, -0.4957589496572501915214079952),
        (7, 0.1664377182454986536961530415e+01),
        (8, -0.3503288487499736816886487290),
        (9, 0.3341791187130174790297318841),
        (10, 0.8192320648511571246570742613e-01),
        (11, -0.2235530786388629525884427845e-01),
    ];
    /// The 3rd-order estimator's weights subtracted from b (Hairer's BHH).
    pub(super) const BHH: &[(usize, f64)] = &[
        (0, 0.244094488188976377952755905512),
        (8, 0.733846688281611857341361741547),
        (11, 0.220588235294117647058823529412e-1),
    ];
    /// Coefficients of the dense output's four highest terms (Hairer's D).
    pub(super) const D: [&[(usize, f64)]; 4] = [
        &[
            (0, -0.84289382761090128651353491142e1),
            (5, 0.56671495351937776962531783590),
            (6, -0.30689499459498916912797304727e1),
            (7, 0.23846676565120698287728149680e1),
            (8, 0.21170345824450282767155149946e1),
            (9, -0.87139158377797299206789907490),
            (10, 0.22404374302607882758541771650e1),
            (11, 0.63157877876946881815570249290),
            (12, -0.88990336451333310820698117400e-1),
            (13, 0.18148505520854727256656404962e2),
            (14, -0.91946323924783554000451984436e1),
            (15, -0.44360363875948939664310572000e1),
        ],
        &[
            (0, 0.10427508642579134603413151009e2),
            (5, 0.24228349177525818288430175319e3),
            (6, 0.16520045171727028198505394887e3),
            (7, -0.37454675472269020279518312152e3),
            (8, -0.22113666853125306036270938578e2),
            (9, 0.77334326684722638389603898808e1),
            (10, -0.30674084731089398182061213626e2),
            (11, -0.93321305264302278729567221706e1),
            (12, 0.15697238121770843886131091075e2),
            (13, -0.31139403219565177677282850411e2),
            (14, -0.93529243588444783865713862664e1),
            (15, 0.35816841486394083752465898540e2),
        ],
        &[
            (0, 0.19985053242002433820987653617e2),
            (5, -0.38703730874935176555105901742e3),
            (6, -0.18917813819516756882830838328e3),
            (7, 0.52780815920542364900561016686e3),
            (8, -0.11573902539959630126141871134e2),
            (9, 0.68812326946963000169666922661e1),
            (10, -0.10006050966910838403183860980e1),
            (11, 0.77771377980534432092869265740),
            (12, -0.27782057523535084065932004339e1),
            (13, -0.60196695231264120758267380846e2),
            (14, 0.84320405506677161018159903784e2),
            (15, 0.11992291136182789328035130030e2),
        ],
        &[
            (0, -0.25693933462703749003312586129e2),
            (5, -0.15418974869023643374053993627e3),
            (6, -0.23152937917604549567536039109e3),
            (7, 0.35763911791061412378285349910e3),
            (8, 0.93405324183624310003907691704e2),
            (9, -0.37458323136451633156875139351e2),
            (10, 0.10409964950896230045147246184e3),
            (11, 0.29840293426660503123344363579e2),
            (12, -0.43533456590011143754432175058e2),
            (13, 0.96324553959188282948394950600e2),
            (14, -0.39177261675615439165231486172e2),
            (15, -0.14972683625798562581422125276e3),
        ],
    ];
}

/// y0 + h Σ_j a_j k_j over the nonzero coefficients `row`.
#[inline(always)]
fn stage_point<const N: usize>(
    y0: &SVector<f64, N>,
    h: f64,
    row: &[(usize, f64)],
    k: &[SVector<f64, N>; 16],
) -> SVector<f64, N> {
    y0 + combination(row, k) * h
}

/// Σ_j a_j k_j over the nonzero coefficients `row`.
#[inline(always)]
fn combination<const N: usize>(row: &[(usize, f64)], k: &[SVector<f64, N>; 16]) -> SVector<f64, N> {
    let mut y = SVector::<f64, N>::zeros();
    for &(j, a) in row {
        y.axpy(a, &k[j], 1.0);
    }
    y
}

/// One DOP853 step (the 8(5,3) pair: 8th-order solution, its error estimated from the 5th- and
/// 3rd-order embedded ones as in Hairer's code), written into `step`; `f(t, y, ẏ)` is the vector
/// field, `dy0` = f(t0, y0), and the stages are kept in `stages` for [`dop853_dense_into`].
/// Twelve evaluations, the last at the step's end (`step.dy1`, first same as last). Its dense
/// output is the cubic Hermite interpolant ([`Dense::Hermite`]) until completed.
#[allow(clippy::too_many_arguments)]
pub fn dop853_step_into<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>, &mut SVector<f64, N>) -> Result<(), E>,
    t0: f64,
    y0: &SVector<f64, N>,
    dy0: &SVector<f64, N>,
    h: f64,
    tol: &Tolerance<N>,
    stages: &mut Dop853Stages<N>,
    step: &mut Step<N>,
) -> Result<(), E> {
    use dop853::{A, BHH, C, E5};
    let k = &mut stages.k;
    k[0] = *dy0;
    for i in 1..12 {
        let y = stage_point(y0, h, A[i], k);
        f(t0 + C[i] * h, &y, &mut k[i])?;
    }
    let weighted = combination(A[12], k);
    step.y1 = y0 + weighted * h;
    f(t0 + h, &step.y1, &mut step.dy1)?;
    k[12] = step.dy1;
    let y1 = &step.y1;
    // The 5th-order estimate and the 3rd-order one (b − b̂, in Hairer's scaling), each per unit h.
    let e5 = combination(E5, k);
    let mut e3 = weighted;
    for &(j, b) in BHH {
        e3.axpy(-b, &k[j], 1.0);
    }
    let (mut sum5, mut sum3) = (0.0, 0.0);
    for i in 0..N {
        let sc = tol.scale(i, y0, y1);
        sum5 += (e5[i] / sc).powi(2);
        sum3 += (e3[i] / sc).powi(2);
    }
    // (A NaN in the stages makes the error NaN, and so infinite below: the step is rejected.)
    let denominator = sum5 + 0.01 * sum3;
    let error = if denominator == 0.0 {
        0.0
    } else {
        h.abs() * sum5 / (denominator * N as f64).sqrt()
    };
    hermite_into(step, y0, dy0, h);
    finish(step, t0, h, error);
    Ok(())
}

/// Completes the dense output of the DOP853 step `step` whose stages are `stages` with its
/// 7th-order continuous extension: three more evaluations of `f`, within the step. Nothing to do
/// for a step whose dense output is complete already.
pub fn dop853_dense_into<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>, &mut SVector<f64, N>) -> Result<(), E>,
    stages: &mut Dop853Stages<N>,
    step: &mut Step<N>,
) -> Result<(), E> {
    use dop853::{A, C, D};
    if step.dense_output != Dense::Hermite {
        return Ok(());
    }
    let (t0, h, y0) = (step.t0, step.h, step.dense[0]);
    let k = &mut stages.k;
    for i in 13..16 {
        let y = stage_point(&y0, h, A[i], k);
        f(t0 + C[i] * h, &y, &mut k[i])?;
    }
    for (m, row) in D.iter().enumerate() {
        step.dense[4 + m] = combination(row, k) * h;
    }
    step.dense_output = Dense::Seventh;
    Ok(())
}

/// The step-size factor for the next DOP853 step after one with scaled error `error` (safety
/// 0.9, exponent 1/8, bounded to [1/3, 6], as in Hairer's code).
pub fn dop853_step_factor(error: f64) -> f64 {
    if error <= 0.0 {
        return 6.0;
    }
    (0.9 * error.powf(-1.0 / 8.0)).clamp(1.0 / 3.0, 6.0)
}

/// The step-size factor for the next step after a step with scaled error `error`
/// (safety 0.9, bounded to [0.2, 5]).
pub fn step_factor(error: f64) -> f64 {
    if error <= 0.0 {
        return 5.0;
    }
    (0.9 * error.powf(-0.2)).clamp(0.2, 5.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    /// Harmonic oscillator y'' = −y: steps and dense output against the exact solution.
    #[test]
    fn dopri5_step_and_dense_output_are_fifth_and_fourth_order() {
        let mut f = |_t: f64, y: &Vector2<f64>| -> Result<Vector2<f64>, ()> {
            Ok(Vector2::new(y[1], -y[0]))
        };
        let tol = Tolerance {
            relative: 1e-6,
            absolute: Vector2::repeat(1e-6),
        };
        let y0 = Vector2::new(1.0, 0.0);
        let mut errs = vec![];
        let mut dense_errs = vec![];
        for h in [0.1, 0.05] {
            let dy0 = f(0.0, &y0).unwrap();
            let s = dopri5_step(&mut f, 0.0, &y0, &dy0, h, &tol).unwrap();
            errs.push((s.y1[0] - h.cos()).abs());
            let tm = 0.37 * h;
            dense_errs.push((s.interpolate(tm)[0] - tm.cos()).abs());
            assert!((s.interpolate(0.0) - y0).norm() < 1e-15);
            assert!((s.interpolate(h) - s.y1).norm() < 1e-15);
        }
        // Local error O(h^6) for the step, O(h^5) for the interpolant.
        assert!(errs[0] / errs[1] > 40.0, "step order: {errs:?}");
        assert!(
            dense_errs[0] / dense_errs[1] > 20.0,
            "dense order: {dense_errs:?}"
        );
    }

    /// DOP853 on y'' = −y against the exact solution: the step's local error O(h⁹), the 7th-order
    /// dense output's O(h⁸), both interpolants exact at the step's ends; the cubic Hermite one
    /// before completion is the poorer; the error estimate shrinks with h.
    #[test]
    fn dop853_step_and_dense_output_are_eighth_and_seventh_order() {
        let mut f = |_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>| -> Result<(), ()> {
            *dy = Vector2::new(y[1], -y[0]);
            Ok(())
        };
        let tol = Tolerance {
            relative: 1e-6,
            absolute: Vector2::repeat(1e-6),
        };
        let y0 = Vector2::new(1.0, 0.0);
        let dy0 = Vector2::new(0.0, -1.0);
        let (mut errs, mut dense_errs, mut estimates) = (vec![], vec![], vec![]);
        for h in [0.8, 0.4] {
            let mut stages = Dop853Stages::zeroed();
            let mut s = Step::zeroed();
            dop853_step_into(&mut f, 0.0, &y0, &dy0, h, &tol, &mut stages, &mut s).unwrap();
            errs.push((s.y1[0] - h.cos()).abs());
            estimates.push(s.error);
            let tm = 0.37 * h;
            assert_eq!(s.dense_output, Dense::Hermite);
            let hermite = (s.interpolate(tm)[0] - tm.cos()).abs();
            assert!((s.interpolate(0.0) - y0).norm() < 1e-15);
            assert!((s.interpolate(h) - s.y1).norm() < 1e-15);
            dop853_dense_into(&mut f, &mut stages, &mut s).unwrap();
            assert_eq!(s.dense_output, Dense::Seventh);
            let seventh = (s.interpolate(tm)[0] - tm.cos()).abs();
            dense_errs.push(seventh);
            assert!(seventh < hermite / 100.0, "{seventh} vs Hermite {hermite}");
            assert!((s.interpolate(0.0) - y0).norm() < 1e-15);
            assert!((s.interpolate(h) - s.y1).norm() < 1e-15);
        }
        assert!(errs[0] / errs[1] > 256.0, "step order: {errs:?}");
        assert!(
            dense_errs[0] / dense_errs[1] > 128.0,
            "dense order: {dense_errs:?}"
        );
        assert!(estimates[0] > estimates[1] * 100.0, "{estimates:?}");
    }

    /// A stage that is not finite makes each pair's error infinite: the step is rejected, never
    /// accepted with a NaN state.
    #[test]
    fn a_non_finite_stage_rejects_the_step() {
        // The third evaluation of the step is NaN.
        let field = || {
            let mut calls = 0;
            move |_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>| -> Result<(), ()> {
                calls += 1;
                *dy = if calls == 3 {
                    Vector2::new(f64::NAN, 0.0)
                } else {
                    Vector2::new(y[1], -y[0])
                };
                Ok(())
            }
        };
        let tol = Tolerance {
            relative: 1e-6,
            absolute: Vector2::repeat(1e-6),
        };
        let (y0, dy0) = (Vector2::new(1.0, 0.0), Vector2::new(0.0, -1.0));
        let mut stages = Dop853Stages::zeroed();
        let mut s = Step::zeroed();
        dop853_step_into(&mut field(), 0.0, &y0, &dy0, 0.1, &tol, &mut stages, &mut s).unwrap();
        assert_eq!(s.error, f64::INFINITY);
        let mut s = Step::zeroed();
        dopri5_step_into(&mut field(), 0.0, &y0, &dy0, 0.1, &tol, &mut s).unwrap();
        assert_eq!(s.error, f64::INFINITY);
        let mut s = Step::zeroed();
        extended54_step_into(&mut field(), 0.0, &y0, &dy0, 0.1, None, &tol, &mut s).unwrap();
        assert_eq!(s.error, f64::INFINITY);
    }

    /// A pendulum at large amplitude (θ̈ = −sin θ) with a forcing in time, so that every
    /// elementary differential of order up to 5 is excited: from the same state, the pair of
    /// extended stability's step against the exact flow (DOP853 in 64 small steps) has a local
    /// error O(h⁶), its error estimate (of the embedded 4th-order solution) O(h⁵), and its dense
    /// output (the cubic Hermite interpolant) O(h⁴), exact at the ends.
    #[test]
    fn extended_pair_step_estimate_and_dense_output_are_of_orders_five_four_and_three() {
        fn field(t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) -> Result<(), ()> {
            *dy = Vector2::new(y[1], -y[0].sin() + 0.3 * (1.7 * t).cos());
            Ok(())
        }
        let mut f = field;
        let tol = Tolerance {
            relative: 0.0,
            absolute: Vector2::repeat(1.0),
        };
        // The flow from 0 to t1 by DOP853 in 64 steps.
        let exact = |y0: &Vector2<f64>, t1: f64| {
            let (mut t, mut y, mut g) = (0.0, *y0, field);
            let n = 64;
            for _ in 0..n {
                let mut dy = Vector2::zeros();
                g(t, &y, &mut dy).unwrap();
                let (mut stages, mut s) = (Dop853Stages::zeroed(), Step::zeroed());
                let h = t1 / n as f64;
                dop853_step_into(&mut g, t, &y, &dy, h, &tol, &mut stages, &mut s).unwrap();
                (t, y) = (t + h, s.y1);
            }
            y
        };
        let y0 = Vector2::new(1.2, 0.4);
        let mut dy0 = Vector2::zeros();
        f(0.0, &y0, &mut dy0).unwrap();
        let (mut errs, mut estimates, mut dense_errs) = (vec![], vec![], vec![]);
        let mut three_point_errs = vec![];
        for h in [0.4, 0.2, 0.1] {
            let mut s = Step::zeroed();
            extended54_step_into(&mut f, 0.0, &y0, &dy0, h, None, &tol, &mut s).unwrap();
            assert_eq!(s.dense_output, Dense::Hermite);
            errs.push((s.y1 - exact(&y0, h)).norm());
            estimates.push(s.error);
            let tm = 0.37 * h;
            dense_errs.push((s.interpolate(tm) - exact(&y0, tm)).norm());
            assert!((s.interpolate(0.0) - y0).norm() < 1e-15);
            assert!((s.interpolate(h) - s.y1).norm() < 1e-15);
            // With the start of a step before, 0.8 h earlier on the same solution.
            let t_before = -0.8 * h;
            let y_before = exact(&y0, t_before);
            let mut dy_before = Vector2::zeros();
            field(t_before, &y_before, &mut dy_before).unwrap();
            let previous = Some((t_before, &y_before, &dy_before));
            let mut p = Step::zeroed();
            extended54_step_into(&mut f, 0.0, &y0, &dy0, h, previous, &tol, &mut p).unwrap();
            assert_eq!(p.dense_output, Dense::ThreePoint);
            assert_eq!((p.y1, p.error), (s.y1, s.error));
            three_point_errs.push((p.interpolate(tm) - exact(&y0, tm)).norm());
            assert!((p.interpolate(0.0) - y0).norm() < 1e-15);
            assert!((p.interpolate(h) - p.y1).norm() < 1e-15);
        }
        for k in 0..2 {
            let (step, estimate, dense) = (
                errs[k] / errs[k + 1],
                estimates[k] / estimates[k + 1],
                dense_errs[k] / dense_errs[k + 1],
            );
            assert!((48.0..80.0).contains(&step), "step order: {errs:?}");
            assert!(
                (24.0..40.0).contains(&estimate),
                "estimate order: {estimates:?}"
            );
            assert!((12.0..20.0).contains(&dense), "dense order: {dense_errs:?}");
            let three = three_point_errs[k] / three_point_errs[k + 1];
            assert!(
                (48.0..80.0).contains(&three),
                "three-point order: {three_point_errs:?}"
            );
        }
    }

    /// On ẏ = λ y with λ < 0 the pair of extended stability's step multiplies y by its stability
    /// polynomial R(h λ): |R| ≤ 1 up to h |λ| = 8.75 (and at most 0.9 beyond 1 and below 8.7),
    /// against the Dormand–Prince 5(4) pair's 3.31.
    #[test]
    fn extended_pair_is_stable_on_the_real_axis_to_eight_and_three_quarters() {
        let tol = Tolerance {
            relative: 0.0,
            absolute: Vector1::repeat(1.0),
        };
        let growth = |hl: f64, extended: bool| {
            let mut f = |_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>| -> Result<(), ()> {
                *dy = y * hl;
                Ok(())
            };
            let (y0, dy0) = (Vector1::new(1.0), Vector1::new(hl));
            let mut s = Step::zeroed();
            if extended {
                extended54_step_into(&mut f, 0.0, &y0, &dy0, 1.0, None, &tol, &mut s).unwrap();
            } else {
                dopri5_step_into(&mut f, 0.0, &y0, &dy0, 1.0, &tol, &mut s).unwrap();
            }
            s.y1[0].abs()
        };
        for k in 1..=870 {
            let z = -(k as f64) / 100.0;
            let r = growth(z, true);
            assert!(r <= if k > 100 { 0.9 } else { 1.0 }, "|R({z})| = {r}");
        }
        assert!(growth(-8.8, true) > 1.0);
        assert!(growth(-3.3, false) <= 1.0 && growth(-3.35, false) > 1.0);
    }

    /// The 8(5,3) pair's step on ẏ = λ y multiplies y by |R(h λ)| ≤ 1 up to h |λ| = 6.39 and
    /// beyond 1 at 6.4: the bound from which its largest step in a run is set (1.5 times
    /// `max_step`, where the 5(4) pair, stable to 3.31, is stable at `max_step`).
    #[test]
    fn dop853_is_stable_on_the_real_axis_to_six_point_three_nine() {
        let tol = Tolerance {
            relative: 0.0,
            absolute: Vector1::repeat(1.0),
        };
        let mut stages = Dop853Stages::zeroed();
        let mut growth = |hl: f64| {
            let mut f = |_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>| -> Result<(), ()> {
                *dy = y * hl;
                Ok(())
            };
            let (y0, dy0) = (Vector1::new(1.0), Vector1::new(hl));
            let mut s = Step::zeroed();
            dop853_step_into(&mut f, 0.0, &y0, &dy0, 1.0, &tol, &mut stages, &mut s).unwrap();
            s.y1[0].abs()
        };
        for k in 1..=639 {
            let z = -(k as f64) / 100.0;
            let r = growth(z);
            assert!(r <= 1.0, "|R({z})| = {r}");
        }
        assert!(growth(-6.4) > 1.0);
    }
}
