//! Stage 3, locate: the guards at the accepted step's end and, if one fired, the earliest
//! instant at which one did, by bisection on the dense output (to the event tolerance).

use super::event::SimError;
use super::integrate::{complete_dense, guards_at, last_stage, stepper, Accepted};
use super::Simulation;
use crate::closed_loop::{state_at, N};
use crate::contact::GuardValues;
use crate::integrate::Step;
use crate::model::FINGERS;
use crate::state::State;

/// Where the step ends and why.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepEnd {
    /// The time the state is advanced to: the located event, or the step's end [s].
    pub time: f64,
    /// The located state event strictly inside the step, if any [s].
    pub event_time: Option<f64>,
    /// Whether a guard fired by the step's end (its zero may lie at the end itself).
    pub crossing: bool,
    /// Whether the step ends on a time event (and no state event cut it short).
    pub at_time_event: bool,
    /// The state at the accepted step's end, with the step's contact modes (not visited when
    /// the step is cut short at an event).
    pub end_state: State,
    /// The guards there.
    pub guards: GuardValues,
}

/// The guards at the step's end and the first event inside the step; the step's dense output
/// completed first when anything may read it ([`dense_read`]).
pub(super) fn first_event(sim: &mut Simulation, acc: &mut Accepted) -> Result<StepEnd, SimError> {
    let end_state = acc.end_state(sim);
    let g1 = guards_at(sim, &end_state, last_stage(sim));
    let g0 = stepper(sim).guards;
    let crossing = g0.crossed_by(&g1);
    let peaks = interior_peaks(sim, acc);
    if peaks.iter().any(|&p| p) || dense_read(sim, acc, crossing, &end_state) {
        complete_dense(sim, acc)?;
    }
    let mut event_time = None;
    if crossing {
        let te = bisect(sim, &acc.step, &g0, acc.t1)?;
        if te < acc.t1 {
            event_time = Some(te);
        }
    }
    for (i, &peak) in peaks.iter().enumerate() {
        if peak && acc.stage_peaks[i].1 < event_time.unwrap_or(acc.t1) {
            locate_peak(sim, acc, i, event_time.unwrap_or(acc.t1))?;
        }
    }
    Ok(StepEnd {
        time: event_time.unwrap_or(acc.t1),
        event_time,
        crossing,
        at_time_event: event_time.is_none() && acc.lands,
        end_state,
        guards: g1,
    })
}

/// Per finger, whether a stage inside the step (not at its end) had a larger force ratio than the
/// run's largest so far and than the step's end: the force angle peaked inside the step, and the
/// peak is located.
fn interior_peaks(sim: &Simulation, acc: &Accepted) -> [bool; FINGERS] {
    let end = &last_stage(sim).evaluation;
    let stats = &sim.data.stats;
    std::array::from_fn(|i| {
        let at_end = end.force_ratio(i).unwrap_or(0.0);
        let (ratio, at) = acc.stage_peaks[i];
        at < acc.t1 && ratio > at_end && stats.max_force_ratio(i).is_none_or(|r| ratio > r)
    })
}

/// The largest force angle of finger `i` within the accepted step up to `until`, located on its
/// dense output by Brent's method (golden sections and parabolic steps) from the best stage, to
/// 1e-5 of the interval (the angle, quadratic about its peak, is then within round-off of it);
/// kept in the run's largest force angles. (Of a pressing contact: f_i > 0.)
fn locate_peak(sim: &mut Simulation, acc: &Accepted, i: usize, until: f64) -> Result<(), SimError> {
    let step = &acc.step;
    // The negative ratio |λ_i|/f_i at t, minimised.
    // (Evaluated into the recorded instants' workspace: the same values as a fresh closed
    // loop's, without building one for each trial instant.)
    let mut cost = |t: f64| -> Result<f64, SimError> {
        let y = sim.workspace.coast.dense(step, t);
        let s = state_at(&sim.data.state, t, &y);
        let closed = &mut sim.workspace.record;
        closed.evaluate(&sim.model, &sim.data.hands, &s)?;
        sim.data.stats.evaluations += 1;
        Ok(closed
            .evaluation
            .force_ratio(i)
            .map_or(f64::INFINITY, |r| -r))
    };
    let tolerance = 1e-5 * (until - step.t0);
    let (_, least) = brent_minimum(&mut cost, step.t0, until, acc.stage_peaks[i].1, tolerance)?;
    let largest = -least;
    if largest.is_finite() {
        sim.data.stats.keep_force_ratio(i, largest);
    }
    Ok(())
}

/// The minimum of `f` on [a, b] from the first guess `x` by Brent's method (Brent 1973, ch. 5:
/// golden-section steps, parabolic ones where they are safe), to the absolute tolerance
/// `tolerance` in the argument: (argument, value).
fn brent_minimum<E>(
    f: &mut impl FnMut(f64) -> Result<f64, E>,
    mut a: f64,
    mut b: f64,
    x: f64,
    tolerance: f64,
) -> Result<(f64, f64), E> {
    const GOLDEN: f64 = 0.381_966_011_250_105_1; // (3 − √5)/2
    let mut x = x.clamp(a, b);
    let mut fx = f(x)?;
    let (mut w, mut v, mut fw, mut fv) = (x, x, fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let middle = 0.5 * (a + b);
        let tol1 = tolerance.max(4.0 * f64::EPSILON * x.abs());
        let tol2 = 2.0 * tol1;
        if (x - middle).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // A parabola through x, w and v.
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(middle - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= middle { a - x } else { b - x };
            d = GOLDEN * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u)?;
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    Ok((x, fx))
}

/// Whether the accepted step's dense output may be read: a guard fired in it (the event is
/// located on it), a recorded instant falls in it, the settle time may be located in it
/// (something moved at its start and everything is about at rest at its end, or it lands on a
/// time event, whose changes come after it), the drop (no contact holds the object), or the
/// step pauses a prefix (it is finished later).
fn dense_read(sim: &Simulation, acc: &Accepted, crossing: bool, end_state: &State) -> bool {
    let d = &sim.data;
    let recorded = sim.options.record_interval.is_some()
        && stepper(sim)
            .next_record
            .is_some_and(|tk| tk <= acc.t1 + 1e-12);
    // (The settle test reads the state after the projection, within round-off of the end's,
    // and after the sleep test, which stills fingers slower than its rate: below that rate the
    // settle speed is always taken as reachable.)
    let settle = sim.options.settle_speed;
    let settling = d.last_motion == Some(acc.step.t0)
        && (acc.lands
            || settle <= super::sleep::SLEEP_RATE
            || end_state.max_speed() < 1.001 * settle + 1e-9);
    let free = !end_state.modes.iter().any(|m| m.touching());
    crossing || recorded || settling || free || acc.lands || sim.pause_at == Some(acc.t1)
}

/// The earliest instant in the step at which a guard that was non-negative at its start is
/// negative, as the right end of a bracket narrower than the event tolerance.
fn bisect(
    sim: &mut Simulation,
    step: &Step<N>,
    g0: &GuardValues,
    t1: f64,
) -> Result<f64, SimError> {
    let value_at = |sim: &mut Simulation, t: f64| -> Result<GuardValues, SimError> {
        let y = sim.workspace.coast.dense(step, t);
        let s = state_at(&sim.data.state, t, &y);
        sim.workspace
            .record
            .evaluate(&sim.model, &sim.data.hands, &s)?;
        sim.data.stats.evaluations += 1;
        Ok(guards_at(sim, &s, &sim.workspace.record))
    };
    // Bisection on "some guard has crossed by t", which finds the earliest crossing.
    if !g0.crossed_by(&value_at(sim, t1)?) {
        return Ok(t1);
    }
    let tolerance = sim.options.event_tolerance;
    let crossed = |t: f64| -> Result<bool, SimError> { Ok(g0.crossed_by(&value_at(sim, t)?)) };
    let (_, hi) = bracket(step.t0, t1, tolerance, crossed)?;
    Ok(hi)
}

/// The bracket [lo, hi], narrower than `tolerance`, of the instant at which `past` turns true
/// between `lo` (false there) and `hi` (true there), by bisection: for the guards' crossings,
/// the settle time and the drop.
pub(super) fn bracket<E>(
    mut lo: f64,
    mut hi: f64,
    tolerance: f64,
    mut past: impl FnMut(f64) -> Result<bool, E>,
) -> Result<(f64, f64), E> {
    while hi - lo > tolerance {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if past(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::brent_minimum;

    /// A smooth function with its minimum inside the interval, away from the first guess: found
    /// to the tolerance, in far fewer evaluations than golden sections alone would take.
    #[test]
    fn brent_finds_a_smooth_minimum_to_its_tolerance() {
        let minimum = 0.731_f64;
        let mut evaluations = 0;
        let mut f = |t: f64| -> Result<f64, ()> {
            evaluations += 1;
            Ok(1.0 - (3.0 * (t - minimum)).cos() + 0.2 * (t - minimum).powi(3))
        };
        let (t, value) = brent_minimum(&mut f, 0.0, 1.5, 0.2, 1e-9).unwrap();
        assert!((t - minimum).abs() < 1e-8, "{t}");
        assert!(value.abs() < 1e-15, "{value}");
        // Golden sections alone: log(1.5 / 1e-9) / log(1.618) ≈ 44 evaluations.
        assert!(evaluations < 25, "{evaluations} evaluations");
        // At an end of the interval when the function falls towards it.
        let (t, _) = brent_minimum(&mut |t: f64| Ok::<_, ()>(-t), 0.0, 1.0, 0.5, 1e-9).unwrap();
        assert!(t > 1.0 - 1e-8, "{t}");
    }
}
