//! `handover._core`: the library's scenarios, runs, sweeps and hand policies for Python. The
//! Python package `handover` (python/handover/__init__.py) wraps it.
//!
//! Simulations run with the GIL released; a Python policy takes the GIL at each of its control
//! instants. A Python exception inside a policy (or a command of the wrong type) stops the run
//! and is re-raised, with its traceback, by the call that ran it.

use handover::model::Hand;
use handover::scenario::load::{load, LoadError, Loaded, Origin, Source};
use handover::scenario::summary::Summary;
use handover::sim::{Report, Simulation, Termination};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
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

/// Loads a scenario; a recorded receiver's recording is read relative to the scenario file (a
/// preset's is embedded with it).
fn load_scenario(kind: &str, name: &str, text: &str, sets: Vec<String>) -> PyResult<Loaded> {
    load_resolved(source(kind, name, text), &sets).map_err(value_error)
}

/// [`load_scenario`] without Python.
fn load_resolved(source: Source, sets: &[String]) -> Result<Loaded, LoadError> {
    let mut loaded = load(source, sets)?;
    loaded.resolve_recording(|path| {
        std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read the recording: {e}", path.display()))
    })?;
    Ok(loaded)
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

mod policy;
mod record;
use policy::*;
use record::*;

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
    // The base's run up to the receiver's arrival and on to the start of the transfer,
    // simulated once: the runs that differ from it only in their receiver go on from it, from
    // t_start those whose receiver differs only from then on (bit for bit the runs they would
    // be).
    let prefix = load_resolved(base.clone(), &[]).ok().and_then(|loaded| {
        let mut sim = loaded.build().ok()?;
        sim.options.record_interval = None;
        handover::sim::Prefix::of(&sim)
    });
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
                    let loaded = match load_resolved(base.clone(), sets) {
                        Ok(l) => l,
                        Err(e) => return (None, e.to_string()),
                    };
                    let mut sim = match loaded.build() {
                        Ok(s) => s,
                        Err(e) => return (None, e.to_string()),
                    };
                    sim.options.record_interval = None;
                    let start = std::time::Instant::now();
                    if let Some(forked) = prefix.as_ref().and_then(|p| p.fork(&sim)) {
                        sim = forked;
                    }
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
