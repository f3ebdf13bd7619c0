//! A Python object as a hand policy: its observations as dicts, its commands checked and
//! turned into the library's `Command`.

use crate::*;
use handover::model::Hand;
use handover::strategy::{
    Command, ControlPolicy, EstimatorCommand, GiverPhase, GripCommand, LoadCommand, Observation,
    PhaseChange, PolicyError, ReceiverPhase,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::types::PyDict;

/// A Python policy: an object with `update(obs) -> dict | None` (or a plain callable) and an
/// optional `control_period` [s] (default 1 ms).
pub(crate) struct PyPolicy {
    pub(crate) target: Py<PyAny>,
    pub(crate) period: f64,
    pub(crate) hand: Hand,
    pub(crate) error: ErrorSlot,
}

impl PyPolicy {
    pub(crate) fn new(
        py: Python<'_>,
        target: Py<PyAny>,
        hand: Hand,
        error: ErrorSlot,
    ) -> PyResult<Self> {
        let bound = target.bind(py);
        let period = match bound.getattr("control_period") {
            Ok(v) => v.extract::<f64>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "the {} policy's control_period must be a number of seconds",
                    hand.name()
                ))
            })?,
            Err(_) => 1e-3,
        };
        if !(period.is_finite() && period > 0.0) {
            return Err(PyValueError::new_err(format!(
                "the {} policy's control_period = {period}: expected a positive number of seconds",
                hand.name()
            )));
        }
        if !bound.hasattr("update")? && !bound.is_callable() {
            return Err(PyTypeError::new_err(format!(
                "the {} policy must have a method update(obs) or be callable",
                hand.name()
            )));
        }
        Ok(PyPolicy {
            target,
            period,
            hand,
            error,
        })
    }
}

pub(crate) fn pair(v: &nalgebra::Vector2<f64>) -> (f64, f64) {
    (v.x, v.y)
}

pub(crate) fn triple(v: &nalgebra::Vector3<f64>) -> (f64, f64, f64) {
    (v.x, v.y, v.z)
}

pub(crate) fn observation<'py>(py: Python<'py>, o: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("time", o.time)?;
    d.set_item("hand", o.hand.name())?;
    d.set_item("grasping", o.grasping)?;
    d.set_item(
        "joint_angles",
        o.joint_angles.iter().map(triple).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "joint_rates",
        o.joint_rates.iter().map(triple).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "tip_positions",
        o.tip_positions.iter().map(pair).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "tip_velocities",
        o.tip_velocities.iter().map(pair).collect::<Vec<_>>(),
    )?;
    d.set_item("grip_force", o.grip_force)?;
    d.set_item("load", o.load)?;
    d.set_item("mass_estimate", o.mass_estimate)?;
    d.set_item("tangential_estimates", o.tangential_estimates.to_vec())?;
    Ok(d)
}

pub(crate) const COMMAND_KEYS: [&str; 10] = [
    "grip_force",
    "grip_slope",
    "grip_offset",
    "load",
    "load_rate",
    "load_cap",
    "estimator",
    "estimate",
    "open",
    "phase",
];

pub(crate) fn command(hand: Hand, value: &Bound<'_, PyAny>) -> PyResult<Command> {
    let mut c = Command::default();
    if value.is_none() {
        return Ok(c);
    }
    let d = value.downcast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "the {} policy returned {} ({}): expected a dict of set points or None",
            hand.name(),
            value.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
            value
                .get_type()
                .name()
                .map_or_else(|_| "?".into(), |n| n.to_string()),
        ))
    })?;
    let number = |key: &str| -> PyResult<Option<f64>> {
        match d.get_item(key)? {
            None => Ok(None),
            Some(v) if v.is_none() => Ok(None),
            Some(v) => v.extract::<f64>().map(Some).map_err(|_| {
                PyTypeError::new_err(format!(
                    "the {} policy returned {key} = {}: expected a number",
                    hand.name(),
                    v.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                ))
            }),
        }
    };
    for key in d.keys() {
        let k: String = key.extract().map_err(|_| {
            PyTypeError::new_err("a policy's command keys must be strings".to_string())
        })?;
        if !COMMAND_KEYS.contains(&k.as_str()) && k != "next_update" {
            return Err(PyTypeError::new_err(format!(
                "the {} policy returned an unknown key `{k}`: expected some of {}, next_update",
                hand.name(),
                COMMAND_KEYS.join(", ")
            )));
        }
    }
    if let Some(f) = number("grip_force")? {
        c.grip = Some(GripCommand::Constant(f));
    }
    if let Some(slope) = number("grip_slope")? {
        c.grip = Some(GripCommand::AffineInLoad {
            slope,
            offset: number("grip_offset")?.unwrap_or(0.0),
        });
    }
    if let Some(m) = number("load")? {
        c.load = Some(LoadCommand::Constant(m));
    }
    if let Some(rate) = number("load_rate")? {
        c.load = Some(LoadCommand::Rate {
            rate,
            cap: number("load_cap")?.unwrap_or(f64::INFINITY),
        });
    }
    if let Some(e) = d.get_item("estimator")? {
        if !e.is_none() {
            let s: String = e.extract().unwrap_or_default();
            c.estimator = Some(match s.as_str() {
                "start" => EstimatorCommand::Start {
                    initial: number("estimate")?,
                },
                "hold" => EstimatorCommand::Hold,
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "the {} policy returned estimator = {}: expected \"start\" or \"hold\"",
                        hand.name(),
                        e.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                    )))
                }
            });
        }
    }
    if let Some(o) = d.get_item("open")? {
        c.open = o.is_truthy()?;
    }
    if let Some(p) = d.get_item("phase")? {
        if !p.is_none() {
            let s: String = p.extract().unwrap_or_default();
            let phase = match (hand, s.as_str()) {
                (Hand::Giver, "grasping") => PhaseChange::Giver(GiverPhase::Grasping),
                (Hand::Giver, "following") => PhaseChange::Giver(GiverPhase::Following),
                (Hand::Giver, "ramping") => PhaseChange::Giver(GiverPhase::Ramping),
                (Hand::Giver, "open") => PhaseChange::Giver(GiverPhase::Open),
                (Hand::Receiver, "touching") => PhaseChange::Receiver(ReceiverPhase::Touching),
                (Hand::Receiver, "loading") => PhaseChange::Receiver(ReceiverPhase::Loading),
                (Hand::Receiver, "estimating") => PhaseChange::Receiver(ReceiverPhase::Estimating),
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "the {} policy returned phase = {s:?}: expected one of {}",
                        hand.name(),
                        match hand {
                            Hand::Giver => "grasping, following, ramping, open",
                            Hand::Receiver => "touching, loading, estimating",
                        }
                    )))
                }
            };
            c.phase = Some(phase);
        }
    }
    c.next_update = number("next_update")?;
    Ok(c)
}

impl ControlPolicy for PyPolicy {
    fn control_period(&self) -> f64 {
        self.period
    }

    fn update(&mut self, obs: &Observation) -> Result<Command, PolicyError> {
        Python::with_gil(|py| {
            let result = (|| -> PyResult<Command> {
                let o = observation(py, obs)?;
                let t = self.target.bind(py);
                let value = if t.hasattr("update")? {
                    t.call_method1("update", (o,))?
                } else {
                    t.call1((o,))?
                };
                command(self.hand, &value)
            })();
            result.map_err(|e| {
                let message = e.to_string();
                if let Ok(mut slot) = self.error.lock() {
                    slot.get_or_insert(e);
                }
                PolicyError(message)
            })
        })
    }

    fn boxed_clone(&self) -> Box<dyn ControlPolicy> {
        Box::new(Python::with_gil(|py| PyPolicy {
            target: self.target.clone_ref(py),
            period: self.period,
            hand: self.hand,
            error: self.error.clone(),
        }))
    }

    fn name(&self) -> String {
        format!("the {} policy", self.hand.name())
    }
}
