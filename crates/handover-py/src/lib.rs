//! `handover._core`: the library's scenarios, runs, sweeps and hand policies for Python. The
//! Python package `handover` (python/handover/__init__.py) wraps it.
//!
//! Simulations run with the GIL released; a Python policy takes the GIL at each of its control
//! instants. A Python exception inside a policy (or a command of the wrong type) stops the run
//! and is re-raised, with its traceback, by the call that ran it.

use handover::control::HandMode;
use handover::model::{Hand, FINGERS};
use handover::scenario::load::{load, LoadError, Loaded, Origin, Source};
use handover::scenario::summary::Summary;
use handover::sim::{Event, EventKind, Observer, Report, Sample, Simulation, Termination};
use handover::strategy::{
    Command, ControlPolicy, EstimatorCommand, GiverPhase, GripCommand, LoadCommand, Observation,
    PhaseChange, PolicyError, ReceiverPhase,
};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::sync::{Arc, Mutex};

fn value_error(e: LoadError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn source(kind: &str, name: &str, text: &str) -> Source {
    Source {
        origin: match kind {
            "file" => Origin::File(name.to_owned()),
            "preset" => Origin::Preset(name.to_owned()),
            _ => Origin::Default,
        },
        text: text.to_owned(),
    }
}

fn load_scenario(kind: &str, name: &str, text: &str, sets: Vec<String>) -> PyResult<Loaded> {
    load(source(kind, name, text), &sets).map_err(value_error)
}

/// The names of the embedded presets.
#[pyfunction]
fn preset_names() -> Vec<&'static str> {
    handover::scenario::presets::PRESETS
        .iter()
        .map(|p| p.name)
        .collect()
}

/// The text of a preset (ValueError naming the presets when there is none of that name).
#[pyfunction]
fn preset_text(name: &str) -> PyResult<&'static str> {
    handover::scenario::presets::find(name)
        .map(|p| p.text)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "unknown preset `{name}`: expected one of {}",
                handover::scenario::presets::names()
            ))
        })
}

/// Loads and validates a scenario (ValueError with the CLI's message); returns the whole
/// scenario as TOML.
#[pyfunction]
fn check(kind: &str, name: &str, text: &str, sets: Vec<String>) -> PyResult<String> {
    let loaded = load_scenario(kind, name, text, sets)?;
    loaded.build().map_err(value_error)?;
    toml::to_string(&loaded.scenario).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The first error a policy raised (or a bad return), kept for re-raising after the run.
type ErrorSlot = Arc<Mutex<Option<PyErr>>>;

/// A Python policy: an object with `update(obs) -> dict | None` (or a plain callable) and an
/// optional `control_period` [s] (default 1 ms).
struct PyPolicy {
    target: Py<PyAny>,
    period: f64,
    hand: Hand,
    error: ErrorSlot,
}

impl PyPolicy {
    fn new(py: Python<'_>, target: Py<PyAny>, hand: Hand, error: ErrorSlot) -> PyResult<Self> {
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

fn pair(v: &nalgebra::Vector2<f64>) -> (f64, f64) {
    (v.x, v.y)
}

fn triple(v: &nalgebra::Vector3<f64>) -> (f64, f64, f64) {
    (v.x, v.y, v.z)
}

fn observation<'py>(py: Python<'py>, o: &Observation) -> PyResult<Bound<'py, PyDict>> {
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

const COMMAND_KEYS: [&str; 10] = [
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

fn command(hand: Hand, value: &Bound<'_, PyAny>) -> PyResult<Command> {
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

/// The trajectory as columns (the CSV's names without units).
#[derive(Default)]
struct Columns {
    names: Vec<String>,
    values: Vec<Vec<f64>>,
    modes: [Vec<&'static str>; FINGERS],
    events: Vec<Event>,
}

impl Columns {
    fn new() -> Self {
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

fn phase_name(p: &PhaseChange) -> String {
    let text = match p {
        PhaseChange::Giver(g) => serde_json::to_value(g),
        PhaseChange::Receiver(r) => serde_json::to_value(r),
    };
    text.ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

fn event_dict<'py>(py: Python<'py>, e: &Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", e.time)?;
    let (kind, detail) = match &e.kind {
        EventKind::Phase(p @ PhaseChange::Giver(_)) => {
            ("phase", format!("giver: {}", phase_name(p)))
        }
        EventKind::Phase(p @ PhaseChange::Receiver(_)) => {
            ("phase", format!("receiver: {}", phase_name(p)))
        }
        EventKind::Contact {
            finger,
            from,
            to,
            reason,
        } => (
            "contact",
            format!(
                "finger {}: {} -> {} ({})",
                finger + 1,
                from.name(),
                to.name(),
                reason.name()
            ),
        ),
        EventKind::Impact { finger, .. } => ("impact", format!("finger {}", finger + 1)),
        EventKind::Overlap { finger, .. } => ("overlap", format!("finger {}", finger + 1)),
        EventKind::Sleep { finger, change } => {
            ("sleep", format!("finger {}: {}", finger + 1, change.name()))
        }
        EventKind::Dropped => ("dropped", String::new()),
    };
    d.set_item("kind", kind)?;
    d.set_item("detail", detail)?;
    for i in 0..FINGERS {
        d.set_item(format!("normal_force_{}", i + 1), e.normal_force[i])?;
        d.set_item(format!("tangential_force_{}", i + 1), e.tangential_force[i])?;
    }
    Ok(d)
}

/// A simulation driven from Python: `advance_to(t)`, the state between calls, `result()`.
#[pyclass(module = "handover._core")]
struct Sim {
    sim: Simulation,
    loaded: Loaded,
    columns: Columns,
    report: Option<Report>,
    error: ErrorSlot,
    end_time: f64,
    wall: f64,
}

impl Sim {
    fn raise_policy_error(&self) -> PyResult<()> {
        let taken = self.error.lock().ok().and_then(|mut s| s.take());
        match taken {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (kind, name, text, sets, receiver=None, giver=None))]
    fn new(
        py: Python<'_>,
        kind: &str,
        name: &str,
        text: &str,
        sets: Vec<String>,
        receiver: Option<Py<PyAny>>,
        giver: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        let loaded = load_scenario(kind, name, text, sets)?;
        let mut sim = loaded.build().map_err(value_error)?;
        let error: ErrorSlot = Arc::new(Mutex::new(None));
        for (hand, policy) in [(Hand::Receiver, receiver), (Hand::Giver, giver)] {
            if let Some(p) = policy {
                if hand == Hand::Receiver && !loaded.scenario.has_receiver() {
                    return Err(PyValueError::new_err(
                        "a receiver policy needs a receiver: the scenario has receiver.behaviour = \"none\"",
                    ));
                }
                sim.set_policy(hand, Box::new(PyPolicy::new(py, p, hand, error.clone())?));
            }
        }
        let end_time = sim.options.end_time;
        Ok(Sim {
            sim,
            loaded,
            columns: Columns::new(),
            report: None,
            error,
            end_time,
            wall: 0.0,
        })
    }

    /// Runs on to time `t` (at most the scenario's end time), with the GIL released.
    fn advance_to(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!(
                "advance_to({t}): expected a finite time"
            )));
        }
        if self
            .report
            .as_ref()
            .is_some_and(|r| r.termination != Termination::EndTime)
        {
            return Ok(()); // the run has ended (dropped or failed)
        }
        let target = t.min(self.end_time);
        if target <= self.sim.data.state.time && self.report.is_some() {
            return Ok(());
        }
        self.sim.options.end_time = target;
        let (sim, columns) = (&mut self.sim, &mut self.columns);
        let start = std::time::Instant::now();
        let report = py.allow_threads(|| sim.run(columns));
        self.wall += start.elapsed().as_secs_f64();
        self.sim.options.end_time = self.end_time;
        let failed = matches!(report.termination, Termination::Failed(_));
        self.report = Some(report);
        self.raise_policy_error()?;
        if failed {
            if let Some(Report {
                termination: Termination::Failed(e),
                ..
            }) = &self.report
            {
                return Err(PyRuntimeError::new_err(format!(
                    "the simulation failed: {}",
                    self.loaded.scenario.explain(e)
                )));
            }
        }
        Ok(())
    }

    /// The current time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.sim.data.state.time
    }

    /// The end time of the scenario [s].
    #[getter]
    fn end_time(&self) -> f64 {
        self.end_time
    }

    /// The current state: time, positions and velocities of the generalized coordinates,
    /// contact modes, and each hand's load term, grip force and mass estimate.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let s = &self.sim.data.state;
        d.set_item("t", s.time)?;
        d.set_item("position", PyArray1::from_slice(py, s.position.as_slice()))?;
        d.set_item("velocity", PyArray1::from_slice(py, s.velocity.as_slice()))?;
        let p = s.object_position();
        d.set_item("object", (p.x, p.y, s.object_angle()))?;
        d.set_item(
            "contact_modes",
            s.modes.iter().map(|m| m.name()).collect::<Vec<_>>(),
        )?;
        for hand in Hand::ALL {
            let h = &self.sim.data.hands[hand.index()];
            let m = s.hand_measurement(hand);
            let load = h.load_value(s.time, &m.angles);
            d.set_item(format!("{}_load", hand.name()), load)?;
            d.set_item(
                format!("{}_grip_force", hand.name()),
                h.grip_value(s.time, load),
            )?;
            d.set_item(
                format!("{}_mass_estimate", hand.name()),
                h.mass_estimate(&m.angles),
            )?;
            d.set_item(format!("{}_open", hand.name()), self.sim.hand_open(hand))?;
            d.set_item(
                format!("{}_policy_calls", hand.name()),
                self.sim.data.policy_calls(hand),
            )?;
        }
        Ok(d)
    }

    /// Runs to the end (if not there yet) and returns the result's parts: summary JSON text,
    /// events, trajectory columns, contact modes.
    fn result<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if self.report.is_none()
            || self.report.as_ref().is_some_and(|r| {
                r.termination == Termination::EndTime && self.sim.data.state.time < self.end_time
            })
        {
            self.advance_to(py, self.end_time)?;
        }
        let report = self
            .report
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("no run"))?;
        let summary = Summary::new(&self.loaded.scenario, &self.sim, report, self.wall);
        let json =
            serde_json::to_string(&summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("summary_json", json)?;
        let events = PyList::empty(py);
        for e in &self.columns.events {
            events.append(event_dict(py, e)?)?;
        }
        d.set_item("events", events)?;
        let columns = PyDict::new(py);
        for (name, values) in self.columns.names.iter().zip(&self.columns.values) {
            columns.set_item(name, PyArray1::from_slice(py, values))?;
        }
        for (i, modes) in self.columns.modes.iter().enumerate() {
            columns.set_item(format!("contact_mode_{}", i + 1), modes.clone())?;
        }
        d.set_item("columns", columns)?;
        d.set_item("outcome", summary.outcome.map(|o| o.name()))?;
        Ok(d)
    }
}

/// Runs the scenarios `sets_list` (each a list of `KEY=VALUE` overrides over the base, unrecorded)
/// on `jobs` threads with the GIL released; returns per run its summary JSON, or the error that
/// kept it from running or stopped it. A sweep whose first sample cannot be loaded (a key typo)
/// is a ValueError before anything runs.
#[pyfunction]
#[pyo3(signature = (kind, name, text, sets_list, jobs=None))]
fn sweep_runs(
    py: Python<'_>,
    kind: &str,
    name: &str,
    text: &str,
    sets_list: Vec<Vec<String>>,
    jobs: Option<usize>,
) -> PyResult<Vec<(Option<String>, String)>> {
    if let Some(first) = sets_list.first() {
        load_scenario(kind, name, text, first.clone())?;
    }
    let base = source(kind, name, text);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let out = py.allow_threads(|| {
        use rayon::prelude::*;
        pool.install(|| {
            sets_list
                .par_iter()
                .map(|sets| {
                    let loaded = match load(base.clone(), sets) {
                        Ok(l) => l,
                        Err(e) => return (None, e.to_string()),
                    };
                    let mut sim = match loaded.build() {
                        Ok(s) => s,
                        Err(e) => return (None, e.to_string()),
                    };
                    sim.options.record_interval = None;
                    let start = std::time::Instant::now();
                    let report = sim.run(&mut handover::sim::NoObserver);
                    let wall = start.elapsed().as_secs_f64();
                    let error = match &report.termination {
                        Termination::Failed(e) => loaded.scenario.explain(e),
                        _ => String::new(),
                    };
                    let summary = Summary::new(&loaded.scenario, &sim, &report, wall);
                    (serde_json::to_string(&summary).ok(), error)
                })
                .collect::<Vec<_>>()
        })
    });
    Ok(out)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(preset_names, m)?)?;
    m.add_function(wrap_pyfunction!(preset_text, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_runs, m)?)?;
    m.add_class::<Sim>()?;
    Ok(())
}
