//! A hand as a digital controller: sampled at a fixed control period, read through its
//! sensors (encoder quantisation, seeded angle noise, measured or differentiated joint rates, a
//! measurement delay), its torques held between control instants (zero-order hold), saturated
//! and lagged by its motors (docs/model.md, "Sampled control, sensing and actuation").
//!
//! - [`Sensing`]: what the hand's sensors do to the true joint angles and rates;
//! - [`Actuation`]: torque limits and the first-order motor lag, applied by the controller to
//!   its commanded torques;
//! - [`Held`]: what a controller holds between two control instants (the sensed measurement and
//!   the torques its motors delivered at the last instant);
//! - [`Sampler`]: one hand's sampling clock and sensor state (noise generator, the previous
//!   sample and the rate filter, the delay line), advanced at every control instant.
//!
//! Filter of the differentiated rates (period T, cut-off f_c, τ = 1 / (2π f_c)):
//!
//! ```text
//! d_k = (q̃_k − q̃_{k−1}) / T                  backward difference of the sensed angles
//! v_k = v_{k−1} + α (d_k − v_{k−1}),  α = T / (T + τ)   first-order low-pass (backward Euler)
//! ```
//!
//! with v_0 = 0 at the hand's first control instant (the hand starts at rest).

use super::HandMeasurement;
use crate::strategy::SplitMix64;
use nalgebra::Vector3;

/// Longest measurement delay, in control periods.
pub const MAX_DELAY_SAMPLES: usize = 64;

/// How a hand obtains its joint rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RateSensing {
    /// Measured (a tachometer): the true rate plus seeded Gaussian noise of this standard
    /// deviation [rad/s].
    Measured {
        /// Standard deviation of the rate noise [rad/s].
        noise: f64,
    },
    /// The backward difference of the sensed angles through a first-order low-pass filter of
    /// this cut-off frequency [Hz].
    Differentiated {
        /// Cut-off frequency f_c [Hz].
        cutoff: f64,
    },
}

/// What a hand's sensors do to the true joint angles and rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    /// Encoder resolution: angles are rounded to multiples of it (0: none) [rad].
    pub encoder_resolution: f64,
    /// Standard deviation of the Gaussian noise added to each angle before quantisation [rad].
    pub angle_noise: f64,
    /// How the rates are obtained.
    pub rate: RateSensing,
    /// Measurement delay, in control periods (at most [`MAX_DELAY_SAMPLES`]).
    pub delay_samples: usize,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl Default for Sensing {
    /// Ideal sensors: exact angles and rates, no delay.
    fn default() -> Self {
        Sensing {
            encoder_resolution: 0.0,
            angle_noise: 0.0,
            rate: RateSensing::Measured { noise: 0.0 },
            delay_samples: 0,
            seed: 1,
        }
    }
}

/// A hand's motors: torque limits and first-order lag.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Actuation {
    /// Largest |u| per joint (base outwards), the same for both fingers (None: unlimited) [N·m].
    pub torque_limit: Option<Vector3<f64>>,
    /// Time constant τ_m of the motors' first-order lag τ_m u̇ = u_c − u, between control
    /// instants (None: the commanded torque acts at once) [s].
    pub motor_time_constant: Option<f64>,
}

impl Actuation {
    /// The commanded torques saturated at the limits.
    #[inline]
    pub fn saturate(&self, torques: &mut [Vector3<f64>; 2]) {
        if let Some(limit) = self.torque_limit {
            for u in torques.iter_mut() {
                for j in 0..3 {
                    u[j] = u[j].clamp(-limit[j], limit[j]);
                }
            }
        }
    }
}

/// A control clock: instants `origin + k · period` (no drift), k counted from a restart.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlClock {
    origin: f64,
    ticks: u64,
}

impl ControlClock {
    /// Restarts the count at `origin` [s].
    pub fn restart(&mut self, origin: f64) {
        (self.origin, self.ticks) = (origin, 0);
    }

    /// The first instant of the clock after `t` at `period` [s].
    pub fn next_after(&mut self, t: f64, period: f64) -> f64 {
        loop {
            self.ticks += 1;
            let n = self.origin + self.ticks as f64 * period;
            if n > t {
                return n;
            }
        }
    }
}

/// What a sampled controller holds between two control instants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// The sensed measurement of the last control instant (its time is that instant, t_k).
    pub measurement: HandMeasurement,
    /// The torques the motors delivered at t_k (the lag's initial value) [N·m].
    pub delivered: [Vector3<f64>; 2],
}

/// One hand's sampling clock and sensor state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampler {
    /// Control period T [s].
    pub period: f64,
    /// The sensors.
    pub sensing: Sensing,
    /// The next control instant (None: the first time event at which the hand grasps).
    next: Option<f64>,
    /// Control instants from the first one.
    clock: ControlClock,
    rng: SplitMix64,
    /// The previous sensed angles (for the differentiated rates).
    previous: Option<[Vector3<f64>; 2]>,
    /// The rate filter's state v_k.
    filtered: [Vector3<f64>; 2],
    /// The delay line: the last `delay_samples + 1` sensed measurements, a ring.
    line: [HandMeasurement; MAX_DELAY_SAMPLES + 1],
    /// Samples written to the line so far.
    written: usize,
    /// Control instants so far.
    pub samples: u64,
}

impl Sampler {
    /// A sampler of period `period` [s] with `sensing`; `stream` separates the hands' noise.
    pub fn new(period: f64, sensing: Sensing, stream: u64) -> Self {
        let empty = HandMeasurement {
            time: 0.0,
            angles: [Vector3::zeros(); 2],
            rates: [Vector3::zeros(); 2],
        };
        Sampler {
            period,
            sensing,
            next: None,
            clock: ControlClock::default(),
            rng: SplitMix64::new(
                sensing
                    .seed
                    .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    .wrapping_add(stream),
            ),
            previous: None,
            filtered: [Vector3::zeros(); 2],
            line: [empty; MAX_DELAY_SAMPLES + 1],
            written: 0,
            samples: 0,
        }
    }

    /// The next control instant after `t`, once the hand's clock runs.
    pub fn next_instant(&self, t: f64) -> Option<f64> {
        self.next.filter(|&n| n > t)
    }

    /// Whether a control instant is due at `t` (`grasping`: whether the hand has taken hold,
    /// which starts its clock).
    pub fn due(&self, t: f64, grasping: bool) -> bool {
        match self.next {
            None => grasping,
            Some(n) => t >= n,
        }
    }

    /// Takes the sample of control instant `truth.time` from the true joint angles and rates:
    /// the sensed measurement the controller uses until the next instant (delayed by the
    /// sensing delay, stamped with the instant), and the clock advanced.
    pub fn sample(&mut self, truth: &HandMeasurement) -> HandMeasurement {
        let t = truth.time;
        if self.next.is_none() {
            self.clock.restart(t);
        }
        self.next = Some(self.clock.next_after(t, self.period));
        self.samples += 1;
        let s = self.sensing;
        let mut angles = truth.angles;
        for q in angles.iter_mut() {
            for j in 0..3 {
                let noisy = if s.angle_noise > 0.0 {
                    q[j] + s.angle_noise * self.rng.normal()
                } else {
                    q[j]
                };
                q[j] = if s.encoder_resolution > 0.0 {
                    s.encoder_resolution * (noisy / s.encoder_resolution).round()
                } else {
                    noisy
                };
            }
        }
        let rates = match s.rate {
            RateSensing::Measured { noise } => {
                let mut r = truth.rates;
                if noise > 0.0 {
                    for v in r.iter_mut() {
                        for j in 0..3 {
                            v[j] += noise * self.rng.normal();
                        }
                    }
                }
                r
            }
            RateSensing::Differentiated { cutoff } => {
                let tau = 1.0 / (std::f64::consts::TAU * cutoff);
                let alpha = self.period / (self.period + tau);
                if let Some(prev) = self.previous {
                    for k in 0..2 {
                        let d = (angles[k] - prev[k]) / self.period;
                        self.filtered[k] += (d - self.filtered[k]) * alpha;
                    }
                }
                self.filtered
            }
        };
        self.previous = Some(angles);
        let sensed = HandMeasurement {
            time: t,
            angles,
            rates,
        };
        let size = s.delay_samples.min(MAX_DELAY_SAMPLES) + 1;
        self.line[self.written % size] = sensed;
        self.written += 1;
        // The sample of `delay_samples` instants ago (the first one until there are that many).
        let back = s.delay_samples.min(self.written - 1);
        let mut delayed = self.line[(self.written - 1 - back) % size];
        delayed.time = t;
        delayed
    }
}
