//! The recorder: an [`Observer`] that keeps every recorded instant as a [`Row`] and every event,
//! and moves the progress bar.

use crate::output::TrajectoryStream;
use handover::analysis;
use handover::control::HandMode;
use handover::model::FINGERS;
use handover::sim::{Event, Observer, Sample};
use handover::state::ContactMode;
use indicatif::ProgressBar;

/// One hand's set points and estimates at a recorded instant; `None` where the quantity does
/// not exist (no estimator running, or the hand not grasping).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandRow {
    /// Mass estimate m̂ of eq. (8), while the estimator runs [kg].
    pub mass_estimate: Option<f64>,
    /// Load term m of eq. (6) in effect, while grasping [kg].
    pub load: Option<f64>,
    /// Grip force f_d in effect, while grasping [N].
    pub grip_force: Option<f64>,
    /// Tangential-force estimates N̂ of its two fingers, eq. (7), while grasping [N].
    pub tangential_estimates: [Option<f64>; 2],
}

/// One recorded instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Time t [s].
    pub time: f64,
    /// Object pose [x_o m, y_o m, θ_o rad].
    pub object: [f64; 3],
    /// Object twist [ẋ_o m/s, ẏ_o m/s, θ̇_o rad/s].
    pub object_velocity: [f64; 3],
    /// Joint angles q_ij of finger i, joint j [rad].
    pub joint_angles: [[f64; 3]; FINGERS],
    /// Joint rates q̇_ij [rad/s].
    pub joint_rates: [[f64; 3]; FINGERS],
    /// Fingertip centres p_ti [m].
    pub tips: [[f64; 2]; FINGERS],
    /// Fingertip-centre velocities ṗ_ti [m/s].
    pub tip_velocities: [[f64; 2]; FINGERS],
    /// Normal forces f_i [N].
    pub normal_force: [f64; FINGERS],
    /// Tangential forces λ_i [N].
    pub tangential_force: [f64; FINGERS],
    /// Force angles atan(λ_i / f_i) of touching contacts [rad].
    pub force_angle: [Option<f64>; FINGERS],
    /// Contact heights Y_i on the faces, in the object's frame, of touching contacts [m].
    pub contact_height: [Option<f64>; FINGERS],
    /// Contact modes.
    pub modes: [ContactMode; FINGERS],
    /// Giver (fingers 1, 2) and receiver (fingers 3, 4).
    pub hands: [HandRow; 2],
    /// Lyapunov function V of eq. (24) (analysis::lyapunov_at) [J].
    pub lyapunov: f64,
    /// ∫ Σ u_i·q̇_i dt [J].
    pub actuator_work: f64,
    /// ∫ friction power dt [J].
    pub friction_loss: f64,
    /// ∫ W dt (eq. 25) [J].
    pub damping_loss: f64,
}

impl Row {
    /// The row of a sample.
    pub fn of(s: &Sample) -> Row {
        let state = s.state;
        let e = s.evaluation;
        let angles = analysis::force_angles(e, state);
        let touching = |i: usize| state.modes[i].touching();
        let hand = |h: usize| {
            let out = &s.control[h];
            let grasping = matches!(s.hands[h].mode, HandMode::Grasp);
            let when = |v: f64| grasping.then_some(v);
            HandRow {
                mass_estimate: out.mass_estimate,
                load: when(out.load),
                grip_force: when(out.grip_force),
                tangential_estimates: out.tangential_estimates.map(when),
            }
        };
        let v = state.object_velocity();
        let p = state.object_position();
        Row {
            time: state.time,
            object: [p.x, p.y, state.object_angle()],
            object_velocity: [v.x, v.y, state.object_angular_velocity()],
            joint_angles: std::array::from_fn(|i| state.joint_angles(i).into()),
            joint_rates: std::array::from_fn(|i| state.joint_rates(i).into()),
            tips: std::array::from_fn(|i| e.kinematics[i].tip.into()),
            tip_velocities: std::array::from_fn(|i| e.kinematics[i].tip_velocity.into()),
            normal_force: e.normal_force,
            tangential_force: e.tangential_force,
            force_angle: std::array::from_fn(|i| touching(i).then_some(angles[i])),
            contact_height: std::array::from_fn(|i| {
                touching(i).then_some(e.contacts[i].point_in_object.y)
            }),
            modes: state.modes,
            hands: [hand(0), hand(1)],
            lyapunov: analysis::lyapunov_at(s),
            actuator_work: s.actuator_work,
            friction_loss: s.friction_loss,
            damping_loss: s.damping_loss,
        }
    }
}

/// Keeps the rows and events of a run.
pub struct Recorder {
    /// Every recorded instant, in order.
    pub rows: Vec<Row>,
    /// Every event, in order.
    pub events: Vec<Event>,
    /// Where the rows are also written as they come, if anywhere.
    pub trajectory: Option<TrajectoryStream>,
    /// Whether the rows are kept in `rows` (a streaming recorder for outputs that need no
    /// more than the trajectory keeps none).
    keep_rows: bool,
    progress: ProgressBar,
    /// Whether `progress` is drawn (a hidden bar is not moved).
    drawn: bool,
}

impl Recorder {
    /// A recorder moving `progress` (its position in ms of simulated time).
    pub fn new(progress: ProgressBar) -> Self {
        Recorder {
            rows: Vec::new(),
            events: Vec::new(),
            trajectory: None,
            keep_rows: true,
            drawn: !progress.is_hidden(),
            progress,
        }
    }

    /// A recorder that writes `trajectory.csv` into `stream` as the rows come, and keeps them in
    /// `rows` too if `keep_rows` (for the plots and the report).
    pub fn streaming(progress: ProgressBar, stream: TrajectoryStream, keep_rows: bool) -> Self {
        Recorder {
            trajectory: Some(stream),
            keep_rows,
            ..Recorder::new(progress)
        }
    }
}

impl Observer for Recorder {
    fn sample(&mut self, sample: &Sample) {
        match (&mut self.trajectory, self.keep_rows) {
            (Some(stream), false) => stream.push_with(|| Row::of(sample)),
            (Some(stream), true) => {
                let row = Row::of(sample);
                stream.push(&row);
                self.rows.push(row);
            }
            (None, _) => self.rows.push(Row::of(sample)),
        }
        if self.drawn {
            self.progress
                .set_position((sample.state.time * 1e3).max(0.0) as u64);
        }
    }

    fn event(&mut self, event: &Event) {
        self.events.push(*event);
    }
}
