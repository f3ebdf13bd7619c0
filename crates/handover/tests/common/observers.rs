//! Observers shared by the tests: a recorder that keeps, at every recorded instant, the state,
//! the contact forces and frames, the accelerations, the energies and the Lyapunov function, and
//! every event.

use handover::analysis::lyapunov;
use handover::dynamics::{self, ContactFrame};
use handover::model::{Feature, FINGERS};
use handover::sim::{Event, EventKind, ModeReason, Observer, Sample};
use handover::state::{ContactMode, Coordinates, State};

/// What the tests keep of one recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Rec {
    pub state: State,
    pub normal: [f64; FINGERS],
    pub tangential: [f64; FINGERS],
    pub contacts: [ContactFrame; FINGERS],
    pub acceleration: Coordinates,
    /// Kinetic plus gravitational potential energy of fingers and object [J].
    pub energy: f64,
    /// ∫u·q̇ dt [J].
    pub work: f64,
    /// ∫ friction power dt [J].
    pub friction: f64,
    /// ∫W dt [J].
    pub damping: f64,
    /// The Lyapunov function (24) [J].
    pub lyapunov: f64,
}

impl Rec {
    pub fn t(&self) -> f64 {
        self.state.time
    }
}

#[derive(Debug, Default)]
pub struct Recorder {
    pub recs: Vec<Rec>,
    pub events: Vec<Event>,
}

impl Observer for Recorder {
    fn sample(&mut self, s: &Sample) {
        let e = s.evaluation;
        let r = Rec {
            state: *s.state,
            normal: e.normal_force,
            tangential: e.tangential_force,
            contacts: e.contacts,
            acceleration: e.acceleration,
            energy: dynamics::kinetic_energy(s.model, s.state)
                + dynamics::potential_energy(s.model, s.state),
            work: s.actuator_work,
            friction: s.friction_loss,
            damping: s.damping_loss,
            lyapunov: lyapunov(s.model, s.state, s.hands),
        };
        // A resumed run records its first instant again: keep the newer record.
        match self.recs.last_mut() {
            Some(last) if last.t() == r.t() => *last = r,
            _ => self.recs.push(r),
        }
    }

    fn event(&mut self, e: &Event) {
        self.events.push(*e);
    }
}

impl Recorder {
    /// Contact events (finger, from, to, reason) with their times.
    pub fn contact_events(&self) -> Vec<(f64, usize, ContactMode, ContactMode, ModeReason)> {
        self.events
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Contact {
                    finger,
                    from,
                    to,
                    reason,
                } => Some((e.time, finger, from, to, reason)),
                _ => None,
            })
            .collect()
    }

    /// Feature events (finger, from, to) with their times: a contact passing from an edge onto
    /// a vertex or from a vertex onto an edge.
    pub fn feature_events(&self) -> Vec<(f64, usize, Feature, Feature)> {
        self.events
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Feature {
                    finger, from, to, ..
                } => Some((e.time, finger, from, to)),
                _ => None,
            })
            .collect()
    }

    /// The first instant a contact reached the end of its face (an edge → vertex event).
    pub fn first_corner(&self) -> Option<f64> {
        self.feature_events()
            .into_iter()
            .find(|e| matches!((e.2, e.3), (Feature::Edge(_), Feature::Vertex(_))))
            .map(|e| e.0)
    }

    pub fn samples_between(&self, a: f64, b: f64) -> Vec<Rec> {
        self.recs
            .iter()
            .filter(|r| r.t() > a && r.t() < b)
            .copied()
            .collect()
    }
}

/// One traced instant: t [s], the object pose [m, m, rad], every joint angle [rad], and the
/// actuators' work, friction loss and damping loss [J].
pub type Instant = (f64, [f64; 3], [f64; 12], [f64; 3]);

/// Keeps, at every recorded instant, the object pose, every joint angle and the quadratures, and
/// each finger's largest force angle atan(|λ_i|/f_i) over the instants at which its contact
/// touches and presses [rad].
#[derive(Debug, Default)]
pub struct Trace {
    pub instants: Vec<Instant>,
    pub largest_angle: [f64; FINGERS],
}

impl Observer for Trace {
    fn sample(&mut self, s: &Sample) {
        let p = s.state.object_position();
        let q = std::array::from_fn(|k| s.state.position[k]);
        self.instants.push((
            s.state.time,
            [p.x, p.y, s.state.object_angle()],
            q,
            [s.actuator_work, s.friction_loss, s.damping_loss],
        ));
        for i in 0..FINGERS {
            let f = s.evaluation.normal_force[i];
            if s.state.modes[i].touching() && f > 0.0 {
                let angle = (s.evaluation.tangential_force[i] / f).abs().atan();
                self.largest_angle[i] = self.largest_angle[i].max(angle);
            }
        }
    }
}

/// Runs `sc` built with its options changed by `set`, traced.
pub fn traced(
    sc: &handover::scenario::Scenario,
    set: impl FnOnce(&mut handover::sim::Options),
) -> (handover::sim::Report, Trace) {
    let mut sim = sc.build().expect("the scenario builds");
    set(&mut sim.options);
    let mut trace = Trace::default();
    let report = sim.run(&mut trace);
    (report, trace)
}

/// Asserts that the instants two runs of `name` recorded (up to the shorter's end) fall at the
/// same times, with the object pose within 1e-7 m and 1e-6 rad, every joint angle within 1e-6
/// rad and the energy quadratures (actuators' work, friction and damping losses) within 1e-8 J.
pub fn close_instants(name: &str, a: &Trace, b: &Trace) {
    for ((ta, pa, qa, ea), (tb, pb, qb, eb)) in a.instants.iter().zip(&b.instants) {
        assert_eq!(ta, tb);
        assert!((pa[0] - pb[0]).abs() <= 1e-7, "{name}: x at {ta}");
        assert!((pa[1] - pb[1]).abs() <= 1e-7, "{name}: y at {ta}");
        assert!((pa[2] - pb[2]).abs() <= 1e-6, "{name}: theta at {ta}");
        for k in 0..12 {
            assert!((qa[k] - qb[k]).abs() <= 1e-6, "{name}: joint {k} at {ta}");
        }
        for k in 0..3 {
            assert!(
                (ea[k] - eb[k]).abs() <= 1e-8,
                "{name}: quadrature {k} at {ta}"
            );
        }
    }
}
