//! Recording a run for Python: the trajectory as columns of floats (NaN where a quantity does
//! not exist) and the events as dicts.

use handover::control::HandMode;
use handover::model::FINGERS;
use handover::sim::{Event, Observer, Sample};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The trajectory as columns (the CSV's names without units).
#[derive(Default)]
pub(crate) struct Columns {
    pub(crate) names: Vec<String>,
    pub(crate) values: Vec<Vec<f64>>,
    pub(crate) modes: [Vec<&'static str>; FINGERS],
    pub(crate) events: Vec<Event>,
}

impl Columns {
    pub(crate) fn new() -> Self {
        let mut names: Vec<String> = [
            "t",
            "object_x",
            "object_y",
            "object_theta",
            "object_vx",
            "object_vy",
            "object_omega",
        ]
        .map(String::from)
        .to_vec();
        let per_finger = |n: &mut Vec<String>, name: &str| {
            n.extend((1..=FINGERS).map(|i| format!("{name}_{i}")));
        };
        for name in ["joint_angle", "joint_rate"] {
            for i in 1..=FINGERS {
                names.extend((1..=3).map(|j| format!("{name}_{i}_{j}")));
            }
        }
        for name in [
            "tip_x",
            "tip_y",
            "tip_vx",
            "tip_vy",
            "normal_force",
            "tangential_force",
            "force_angle",
            "contact_height",
        ] {
            per_finger(&mut names, name);
        }
        for hand in ["giver", "receiver"] {
            for q in ["mass_estimate", "load", "grip_force"] {
                names.push(format!("{hand}_{q}"));
            }
        }
        per_finger(&mut names, "tangential_estimate");
        for name in ["lyapunov", "actuator_work", "friction_loss", "damping_loss"] {
            names.push(name.into());
        }
        let values = vec![Vec::new(); names.len()];
        Columns {
            names,
            values,
            ..Columns::default()
        }
    }
}

impl Observer for Columns {
    fn sample(&mut self, s: &Sample) {
        let state = s.state;
        let e = s.evaluation;
        let angles = handover::analysis::force_angles(e, state);
        let touching = |i: usize| state.modes[i].touching();
        let opt = |v: Option<f64>| v.unwrap_or(f64::NAN);
        let mut row: Vec<f64> = Vec::with_capacity(self.names.len());
        let p = state.object_position();
        let v = state.object_velocity();
        row.extend([
            state.time,
            p.x,
            p.y,
            state.object_angle(),
            v.x,
            v.y,
            state.object_angular_velocity(),
        ]);
        for i in 0..FINGERS {
            row.extend(state.joint_angles(i).iter());
        }
        for i in 0..FINGERS {
            row.extend(state.joint_rates(i).iter());
        }
        row.extend((0..FINGERS).map(|i| e.kinematics[i].tip.x));
        row.extend((0..FINGERS).map(|i| e.kinematics[i].tip.y));
        row.extend((0..FINGERS).map(|i| e.kinematics[i].tip_velocity.x));
        row.extend((0..FINGERS).map(|i| e.kinematics[i].tip_velocity.y));
        row.extend(e.normal_force);
        row.extend(e.tangential_force);
        row.extend((0..FINGERS).map(|i| opt(touching(i).then_some(angles[i].to_degrees()))));
        row.extend(
            (0..FINGERS).map(|i| opt(touching(i).then_some(e.contacts[i].point_in_object.y))),
        );
        let grasping = |h: usize| matches!(s.hands[h].mode, HandMode::Grasp);
        for h in 0..2 {
            let out = &s.control[h];
            let when = |v: f64| if grasping(h) { v } else { f64::NAN };
            row.extend([opt(out.mass_estimate), when(out.load), when(out.grip_force)]);
        }
        for h in 0..2 {
            let out = &s.control[h];
            for n in out.tangential_estimates {
                row.push(if grasping(h) { n } else { f64::NAN });
            }
        }
        row.extend([
            handover::analysis::lyapunov(s.model, state, s.hands),
            s.actuator_work,
            s.friction_loss,
            s.damping_loss,
        ]);
        for (c, v) in self.values.iter_mut().zip(row) {
            c.push(v);
        }
        for i in 0..FINGERS {
            self.modes[i].push(state.modes[i].name());
        }
    }

    fn event(&mut self, event: &Event) {
        self.events.push(*event);
    }
}

pub(crate) fn event_dict<'py>(py: Python<'py>, e: &Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", e.time)?;
    // The words of events.csv; impulses as Python's repr writes floats.
    let kind = e.kind.name();
    let detail = e.kind.detail(|v| format!("{v:?}"));
    d.set_item("kind", kind)?;
    d.set_item("detail", detail)?;
    for i in 0..FINGERS {
        d.set_item(format!("normal_force_{}", i + 1), e.normal_force[i])?;
        d.set_item(format!("tangential_force_{}", i + 1), e.tangential_force[i])?;
    }
    Ok(d)
}
