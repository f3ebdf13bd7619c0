//! The Dormand–Prince 5(4) embedded Runge–Kutta pair with its 4th-order continuous extension
//! (Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4–II.6), on fixed-size vectors.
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
    dense: [SVector<f64, N>; 5],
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
            dense: [SVector::zeros(); 5],
        }
    }

    /// The dense-output state at time `t` within the step (4th order).
    pub fn interpolate(&self, t: f64) -> SVector<f64, N> {
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        let d = &self.dense;
        d[0] + (d[1] + (d[2] + (d[3] + d[4] * s1) * s) * s1) * s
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
    f(t0 + C2 * h, &(y0 + k1 * (h * A21)), &mut k2)?;
    f(t0 + C3 * h, &(y0 + (k1 * A31 + k2 * A32) * h), &mut k3)?;
    f(
        t0 + C4 * h,
        &(y0 + (k1 * A41 + k2 * A42 + k3 * A43) * h),
        &mut k4,
    )?;
    f(
        t0 + C5 * h,
        &(y0 + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
        &mut k5,
    )?;
    f(
        t0 + h,
        &(y0 + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
        &mut k6,
    )?;
    step.y1 = y0 + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
    f(t0 + h, &step.y1, &mut step.dy1)?;
    let (y1, k7) = (&step.y1, &step.dy1);
    let err = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
    let mut sum = 0.0;
    for k in 0..N {
        let sc = tol.absolute[k] + tol.relative * y0[k].abs().max(y1[k].abs());
        let e = err[k] / sc;
        sum += e * e;
    }
    let error = (sum / N as f64).sqrt();
    let r2 = y1 - y0;
    let r3 = k1 * h - r2;
    let r4 = r2 - k7 * h - r3;
    let r5 = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
    step.dense = [*y0, r2, r3, r4, r5];
    step.t0 = t0;
    step.h = h;
    step.error = if error.is_finite() {
        error
    } else {
        f64::INFINITY
    };
    Ok(())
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
    use nalgebra::Vector2;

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
}
