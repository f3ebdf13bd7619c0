//! The receiver's haptic cue (its detection of the giver's release, t_b): Algorithm 2's, and a
//! cue relative to the receiver's own ramp (docs/model.md, "The ramp-relative cue").
//!
//! Algorithm 2 fires when both fingertips rise faster than a threshold v_c (9 mm/s). Its own
//! load ramp makes the receiver's tips rise too while the giver still holds (the giver's
//! estimator yields as the object rises): with a heavy object and a fast ramp that rise alone
//! passes v_c, and the cue fires before the release. The ramp-relative cue fires when both tips
//! rise faster than v_c *above the fastest rise the ramp itself produced* up to a window w ago:
//!
//! ```text
//! v(t)   = min(ẏ_t3, ẏ_t4)                                   (own kinematics, J_v q̇)
//! ref(t) = max { v(t_k) : t_start ≤ t_k ≤ t − w }             (detector instants t_k)
//! cue when v(t) − ref(t) > v_c, armed from t_start + 2w on
//! ```
//!
//! While the giver holds, the rise the ramp produces follows the ramp: a start transient (the
//! object pushed up against the giver's yielding estimator, over less than w), then a slowly
//! varying rise; armed once the reference holds the whole first window, the cue compares the
//! rise with the ramp's own and stays quiet. After the release nothing holds the object back
//! and the rise grows without bound. The detector samples v at instants
//! w / [`DETECTOR_SAMPLES`] apart (time events; a sampled hand's at its control instants).

use crate::control::{ControlClock, GraspController, HandMeasurement};

/// Detector instants per window.
pub const DETECTOR_SAMPLES: usize = 50;
const RING: usize = DETECTOR_SAMPLES + 14;

/// The ramp-relative cue's detector: the rises sampled within the last window, and the fastest
/// rise older than the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampRelative {
    /// Window w [s].
    pub window: f64,
    /// Sampled (t_k, v(t_k)) still within the window, oldest first (a ring).
    samples: [(f64, f64); RING],
    first: usize,
    len: usize,
    /// ref: the fastest rise older than the window (None: not armed yet) [m/s].
    pub reference: Option<f64>,
    /// Whether the cue is armed: from t_start + 2w on, when the reference holds the ramp's
    /// first window (its start transient) whole.
    pub armed: bool,
    /// The next detector instant (None: not started) [s].
    next: Option<f64>,
    start: f64,
    clock: ControlClock,
}

/// Both fingertips' upward velocity: the lesser of ẏ_t of the two (the hand's own kinematics
/// at its measurement) [m/s].
pub fn rise(hand: &GraspController, m: &HandMeasurement) -> f64 {
    let v = [0, 1].map(|k| (hand.fingers[k].tip_jacobian(&m.angles[k]) * m.rates[k]).y);
    v[0].min(v[1])
}

impl RampRelative {
    /// A detector of window `window` [s], not started.
    pub fn new(window: f64) -> Self {
        RampRelative {
            window,
            samples: [(0.0, 0.0); RING],
            first: 0,
            len: 0,
            reference: None,
            armed: false,
            next: None,
            start: 0.0,
            clock: ControlClock::default(),
        }
    }

    /// Starts sampling at `t` (the start of the ramp).
    pub fn start(&mut self, t: f64) {
        *self = RampRelative::new(self.window);
        self.start = t;
        self.clock.restart(t);
        self.next = Some(t);
    }

    /// The next detector instant after `t`.
    pub fn next_instant(&self, t: f64) -> Option<f64> {
        self.next.filter(|&n| n > t)
    }

    /// Samples the rise `v` at `t` if a detector instant is due; returns whether it did.
    pub fn sample(&mut self, t: f64, v: f64) -> bool {
        match self.next {
            Some(n) if t >= n => {}
            _ => return false,
        }
        let period = self.window / DETECTOR_SAMPLES as f64;
        self.next = Some(self.clock.next_after(t, period));
        // Samples that have aged past the window join the reference.
        while self.len > 0 && self.samples[self.first].0 <= t - self.window {
            let v_old = self.samples[self.first].1;
            self.reference = Some(self.reference.map_or(v_old, |r| r.max(v_old)));
            self.first = (self.first + 1) % RING;
            self.len -= 1;
        }
        if self.len == RING {
            // Closer than the detector period (a hand sampled faster): keep the newest.
            self.first = (self.first + 1) % RING;
            self.len -= 1;
        }
        self.samples[(self.first + self.len) % RING] = (t, v);
        self.len += 1;
        self.armed = t >= self.start + 2.0 * self.window - 1e-12;
        true
    }

    /// The cue's guard at rise `v` with threshold `threshold`: ref + v_c − v, negative when the
    /// cue fires (None before it is armed).
    pub fn guard(&self, v: f64, threshold: f64) -> Option<f64> {
        self.reference
            .filter(|_| self.armed)
            .map(|r| r + threshold - v)
    }
}
