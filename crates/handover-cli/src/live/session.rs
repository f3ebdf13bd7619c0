//! One connection's simulation: a preset whose receiver is a recorded receiver fed by the
//! person's commands as they come, advanced in chunks to the paced wall clock, and the messages
//! it answers with. No I/O here: the server passes text in and sends the replies out, so that
//! all of it can be tested without a network.
//!
//! The person's hand is the recorded receiver of `receiver.recording` growing as the try goes
//! on: a command that changes the load or grip adds a row holding the values in effect now and a
//! row with the new values [`COMMAND_RAMP`] later (a linear ramp of the set points), so the
//! recording saved at any time is exactly what the receiver did, and replays as a scenario.

use super::protocol::{
    self, ClientMessage, RateLimit, MAX_GRIP_FORCE, MAX_LOAD, MU_RANGE, SPEED_RANGE,
};
use crate::output::report::{geometry, mode_code};
use crate::output::scene::row_frame;
use crate::presets;
use crate::record::Row;
use handover::analysis::RunMetrics;
use handover::scenario::load::{load, Origin, Source};
use handover::scenario::{BehaviourSpec, Scenario};
use handover::sim::{Event, Observer, Report, Sample, Simulation, Termination};
use handover::strategy::{Recording, RecordingRow, RecordingTime};
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

/// The time over which a command's new values are reached (a linear ramp) [s of simulated time].
pub const COMMAND_RAMP: f64 = 0.02;

/// The most simulated time one chunk advances [s]: a server that fell behind the wall clock
/// (a paused process, a slow machine) goes on from where it is rather than racing to catch up.
pub const MAX_CHUNK: f64 = 0.25;

/// What a try is run with.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The preset (it must have a receiver).
    pub preset: String,
    /// `receiver-initiated` or `giver-initiated`.
    pub giver: String,
    /// `ideal` or `coulomb`.
    pub friction: String,
    /// Coulomb friction coefficient μ [-].
    pub mu: f64,
    /// Simulated seconds per wall-clock second [-].
    pub speed: f64,
}

/// How a try ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Finish {
    /// `handed_over`, `giver_kept` or `dropped` (None when the simulation failed).
    pub outcome: Option<&'static str>,
    /// When [s].
    pub time: f64,
    /// When the giver let go [s].
    pub giver_release_time: Option<f64>,
    /// The failure, in the scenario's keys.
    pub error: Option<String>,
}

/// The wall clock's pace: simulated time `sim` at wall-clock `wall`, going on at `speed`.
#[derive(Debug, Clone, Copy)]
struct Pace {
    wall: Instant,
    sim: f64,
}

/// Keeps the last recorded instant of a chunk and the events.
struct Collect<'a> {
    from: f64,
    row: &'a mut Option<Row>,
    events: &'a mut Vec<Event>,
}

impl Observer for Collect<'_> {
    fn sample(&mut self, s: &Sample) {
        if s.state.time >= self.from || self.row.is_none() {
            *self.row = Some(Row::of(s));
        }
    }
    fn event(&mut self, e: &Event) {
        self.events.push(*e);
    }
}

/// One try: the scenario, its simulation and the person's commands.
pub struct Session {
    /// The settings it runs with.
    pub settings: Settings,
    scenario: Scenario,
    sim: Simulation,
    command: (f64, f64),
    paused: bool,
    pace: Pace,
    latest: Option<Row>,
    events: Vec<Event>,
    finish: Option<Finish>,
}

const GIVERS: [&str; 2] = ["receiver-initiated", "giver-initiated"];
const FRICTIONS: [&str; 2] = ["ideal", "coulomb"];

impl Session {
    /// A try of `settings`' preset with the person as its receiver, at simulated time 0 on the
    /// wall clock `now`; the error is the reply's text.
    pub fn start(settings: Settings, now: Instant) -> Result<Session, String> {
        let preset = presets::find(&settings.preset)
            .filter(|p| live_presets().contains(&p.name))
            .ok_or_else(|| {
                format!(
                    "preset = {:?}: expected one of {}",
                    settings.preset,
                    live_presets().join(", ")
                )
            })?;
        if !GIVERS.contains(&settings.giver.as_str()) {
            return Err(format!(
                "giver = {:?}: expected receiver-initiated or giver-initiated",
                settings.giver
            ));
        }
        if !FRICTIONS.contains(&settings.friction.as_str()) {
            return Err(format!(
                "friction = {:?}: expected ideal or coulomb",
                settings.friction
            ));
        }
        let within = |v: f64, (lo, hi): (f64, f64)| v.is_finite() && (lo..=hi).contains(&v);
        if !within(settings.mu, MU_RANGE) {
            return Err(format!(
                "mu = {}: expected a number from {} to {}",
                settings.mu, MU_RANGE.0, MU_RANGE.1
            ));
        }
        if !within(settings.speed, SPEED_RANGE) {
            return Err(format!(
                "speed = {}: expected a number from {} to {}",
                settings.speed, SPEED_RANGE.0, SPEED_RANGE.1
            ));
        }
        let source = Source {
            origin: Origin::Preset(preset.name.to_owned()),
            text: preset.text.to_owned(),
        };
        // The values are checked above: no text of the client's reaches the TOML.
        let sets = [
            "receiver.behaviour=\"recorded\"".to_owned(),
            format!(
                "receiver.recording={:?}",
                file_name(&settings.preset, "csv")
            ),
            "receiver.recording_time=\"absolute\"".to_owned(),
            format!("giver.strategy={:?}", settings.giver),
            format!("contact.friction={:?}", settings.friction),
            format!("contact.mu={:?}", settings.mu),
        ];
        let mut loaded = load(source, &sets).map_err(|e| e.to_string())?;
        let initial_grip = loaded.scenario.receiver.initial_grip;
        let first = RecordingRow {
            time: 0.0,
            load: 0.0,
            grip_force: initial_grip,
        };
        let recording = Recording::new(vec![first]).map_err(|e| e.to_string())?;
        loaded.scenario.receiver.recording_data = Some(Arc::new(recording));
        let mut sim = loaded.build().map_err(|e| e.to_string())?;
        let mut scenario = loaded.scenario;
        // The simulation holds the only reference: the recording grows in place.
        scenario.receiver.recording_data = None;
        let mut latest = None;
        let mut events = Vec::new();
        sim.options.end_time = sim.data.state.time;
        let report = sim.run(&mut Collect {
            from: 0.0,
            row: &mut latest,
            events: &mut events,
        });
        if let Termination::Failed(e) = &report.termination {
            return Err(scenario.explain(e));
        }
        Ok(Session {
            settings,
            scenario,
            sim,
            command: (0.0, initial_grip),
            paused: false,
            pace: Pace {
                wall: now,
                sim: 0.0,
            },
            latest,
            events,
            finish: None,
        })
    }

    /// The simulated time [s].
    pub fn time(&self) -> f64 {
        self.sim.data.state.time
    }

    /// How the try ended, once it has.
    pub fn finish(&self) -> Option<&Finish> {
        self.finish.as_ref()
    }

    /// The person's recording so far (simulation time).
    pub fn recording(&self) -> Option<&Recording> {
        self.sim
            .data
            .receiver_strategy()
            .and_then(|r| r.params.recording.as_deref())
    }

    /// Sets the person's load [kg] and grip [N] (absent: unchanged), applied at the next chunk.
    pub fn command(&mut self, load: Option<f64>, grip_force: Option<f64>) -> Result<(), String> {
        let check = |name: &str, v: f64, max: f64, unit: &str| {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(v)
            } else {
                Err(format!(
                    "{name} = {v}: expected a number of {unit} from 0 to {max}"
                ))
            }
        };
        let load = match load {
            Some(v) => check("load", v, MAX_LOAD, "kg")?,
            None => self.command.0,
        };
        let grip = match grip_force {
            Some(v) => check("grip_force", v, MAX_GRIP_FORCE, "N")?,
            None => self.command.1,
        };
        self.command = (load, grip);
        Ok(())
    }

    /// Pauses or resumes the clock at `now`.
    pub fn set_paused(&mut self, paused: bool, now: Instant) {
        if self.paused && !paused {
            self.pace = Pace {
                wall: now,
                sim: self.time(),
            };
        }
        self.paused = paused;
    }

    /// Whether the clock is stopped.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Jumps to the receiver's contact when before it (the clock goes on from there at `now`).
    pub fn skip_to_contact(&mut self, now: Instant) {
        let contact = self.scenario.timeline.receiver_contact;
        if self.time() < contact && self.finish.is_none() {
            self.advance(contact);
            self.pace = Pace {
                wall: now,
                sim: self.time(),
            };
        }
    }

    /// Advances to the paced wall clock at `now` (at most [`MAX_CHUNK`] at once).
    pub fn tick(&mut self, now: Instant) {
        if self.paused || self.finish.is_some() {
            return;
        }
        let paced = self.pace.sim
            + self.settings.speed * now.saturating_duration_since(self.pace.wall).as_secs_f64();
        let t = self.time();
        if paced > t + MAX_CHUNK {
            self.pace = Pace {
                wall: now,
                sim: t + MAX_CHUNK,
            };
        }
        self.advance(paced.min(t + MAX_CHUNK));
    }

    /// Applies the command at the present time, then runs to `target` (or the end).
    pub fn advance(&mut self, target: f64) {
        let end = self.scenario.timeline.end;
        let t = self.time();
        let target = target.min(end);
        if self.finish.is_some() || target <= t {
            return;
        }
        self.apply_command(t);
        self.sim.options.end_time = target;
        let from = target - self.scenario.simulation.record_interval;
        let report = self.sim.run(&mut Collect {
            from,
            row: &mut self.latest,
            events: &mut self.events,
        });
        let error = match &report.termination {
            Termination::EndTime if report.end_time < end => return,
            Termination::Failed(e) => Some(self.scenario.explain(e)),
            _ => None,
        };
        self.finish = Some(self.finished(&report, error));
    }

    fn finished(&self, report: &Report, error: Option<String>) -> Finish {
        let metrics = RunMetrics::of(&self.sim, report);
        Finish {
            outcome: metrics.outcome.map(|o| o.name()),
            time: report.end_time,
            giver_release_time: metrics.giver_release_time,
            error,
        }
    }

    /// The command as recording rows at `t`: the values in effect now, then the new ones
    /// [`COMMAND_RAMP`] later.
    fn apply_command(&mut self, t: f64) {
        let (load, grip_force) = self.command;
        let Some(recording) = self
            .sim
            .data
            .receiver
            .as_mut()
            .and_then(|r| r.strategy.params.recording.as_mut())
        else {
            return;
        };
        let last = recording.rows()[recording.rows().len() - 1];
        if (last.load, last.grip_force) == (load, grip_force) {
            return;
        }
        let recording = Arc::make_mut(recording);
        let mut rows = Vec::with_capacity(2);
        if last.time < t {
            rows.push(RecordingRow { time: t, ..last });
        }
        rows.push(RecordingRow {
            time: t.max(last.time) + COMMAND_RAMP,
            load,
            grip_force,
        });
        for row in rows {
            // Times only grow and the values were checked: a refusal means the recording is
            // full, and the person's hand then stays as it is.
            if recording.push(row).is_err() {
                return;
            }
        }
    }

    /// The `scene` message: the settings, the geometry and the first frame.
    pub fn scene_message(&self) -> Value {
        let model = &self.sim.model;
        let xs = model.fingers.iter().map(|f| f.base.x);
        let ys = model.fingers.iter().map(|f| f.base.y);
        let reach: f64 = model.fingers[0].links.iter().map(|l| l.length).sum();
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        let s = &self.settings;
        json!({
            "type": "scene",
            "settings": {
                "preset": s.preset, "giver": s.giver, "friction": s.friction, "mu": s.mu,
                "speed": s.speed,
            },
            "geometry": geometry(&self.scenario, model),
            "bounds": [x0 - 0.55 * reach, y0 - 0.02, x1 + 0.55 * reach, y1 + 0.025],
            "timeline": {
                "receiver_contact": self.scenario.timeline.receiver_contact,
                "transfer_start": self.scenario.timeline.transfer_start,
                "end": self.scenario.timeline.end,
            },
            "initial_grip": self.scenario.receiver.initial_grip,
            "frame": self.frame(),
        })
    }

    fn phases(&self) -> Value {
        let d = &self.sim.data;
        json!({
            "giver": serde_json::to_value(d.giver.phase).unwrap_or(Value::Null),
            "receiver": d
                .receiver_strategy()
                .map_or(Value::Null, |r| serde_json::to_value(r.phase).unwrap_or(Value::Null)),
        })
    }

    fn frame(&self) -> Value {
        let Some(row) = &self.latest else {
            return Value::Null;
        };
        let f = row_frame(&self.sim.model, std::slice::from_ref(row), 0);
        json!({
            "t": f.time,
            "object": f.object,
            "chain": f.chain,
            "f": f.normal_force,
            "lambda": f.tangential_force,
            "modes": f.modes.map(mode_code),
            "phases": self.phases(),
        })
    }

    /// The `state` message of the last recorded instant.
    pub fn state_message(&self) -> Option<Value> {
        let row = self.latest.as_ref()?;
        let hand = |k: usize| {
            let h = &row.hands[k];
            json!({
                "mass_estimate": h.mass_estimate,
                "load": h.load,
                "grip_force": h.grip_force,
            })
        };
        Some(json!({
            "type": "state",
            "t": row.time,
            "frame": self.frame(),
            "giver": hand(0),
            "receiver": hand(1),
            "command": {"load": self.command.0, "grip_force": self.command.1},
            "paused": self.paused,
        }))
    }

    /// The `event` messages of the events since the last call.
    pub fn take_event_messages(&mut self) -> Vec<Value> {
        self.events
            .drain(..)
            .map(|e| {
                json!({
                    "type": "event",
                    "t": e.time,
                    "kind": crate::output::event_kind(&e.kind),
                    "detail": crate::output::event_detail(&e.kind),
                })
            })
            .collect()
    }

    /// The `recording` message: the try so far as a recording and a scenario replaying it.
    pub fn save_message(&self, number: u32) -> Value {
        let stem = format!("try-{}-{number}", self.settings.preset);
        let csv_name = format!("{stem}.csv");
        let mut scenario = self.scenario.clone();
        scenario.name = stem.clone();
        scenario.description = format!(
            "A person's try on `handover live` ({}, {} giver, {} friction), replayed",
            self.settings.preset, self.settings.giver, self.settings.friction
        );
        scenario.receiver.behaviour = BehaviourSpec::Recorded;
        scenario.receiver.recording = Some(csv_name.clone());
        scenario.receiver.recording_time = RecordingTime::Absolute;
        let toml = toml::to_string_pretty(&scenario).unwrap_or_default();
        let (csv, rows) = match self.recording() {
            Some(r) => (
                format!(
                    "# A try on `handover live` up to t = {} s: the receiver's load and grip in \
                     simulation time (receiver.recording_time = \"absolute\").\n{}",
                    self.time(),
                    r.to_csv()
                ),
                r.rows().len(),
            ),
            None => (String::new(), 0),
        };
        json!({
            "type": "recording",
            "file": csv_name,
            "csv": csv,
            "rows": rows,
            "scenario_file": format!("{stem}.toml"),
            "scenario": toml,
        })
    }
}

/// The default file name of a try's recording (before it is saved).
fn file_name(preset: &str, ext: &str) -> String {
    format!("try-{preset}.{ext}")
}

/// The presets a person can take part in (those with a receiver).
pub fn live_presets() -> Vec<&'static str> {
    presets::PRESETS
        .iter()
        .filter(|p| {
            toml::from_str::<toml::Table>(p.text).is_ok_and(|t| {
                t.get("receiver")
                    .and_then(|r| r.get("behaviour"))
                    .and_then(|b| b.as_str())
                    != Some("none")
            })
        })
        .map(|p| p.name)
        .collect()
}

/// A connection: its try, the rate limit of its messages and its saved tries.
pub struct Connection {
    session: Option<Session>,
    settings: Settings,
    rate: RateLimit,
    saved: u32,
    reported: bool,
}

/// A JSON reply.
fn reply(v: Value) -> String {
    v.to_string()
}

/// An `error` reply.
pub fn error_reply(message: impl Into<String>) -> String {
    reply(json!({"type": "error", "message": message.into()}))
}

impl Connection {
    /// A connection that will start `preset` (its own giver and friction) at 1× real time.
    pub fn new(preset: &str, now: Instant) -> Self {
        Connection {
            session: None,
            settings: Settings {
                preset: preset.to_owned(),
                giver: String::new(),
                friction: String::new(),
                mu: f64::NAN,
                speed: 1.0,
            },
            rate: RateLimit::new(now),
            saved: 0,
            reported: false,
        }
    }

    /// The `hello` message: the presets and the limits.
    pub fn hello(&self) -> String {
        let presets: Vec<Value> = live_presets()
            .into_iter()
            .filter_map(presets::find)
            .map(|p| json!({"name": p.name, "description": p.description()}))
            .collect();
        reply(json!({
            "type": "hello",
            "version": env!("CARGO_PKG_VERSION"),
            "default_preset": self.settings.preset,
            "presets": presets,
            "limits": {
                "max_load": MAX_LOAD,
                "max_grip_force": MAX_GRIP_FORCE,
                "speed": [SPEED_RANGE.0, SPEED_RANGE.1],
                "mu": [MU_RANGE.0, MU_RANGE.1],
                "max_messages_per_second": protocol::MAX_MESSAGES_PER_SECOND,
                "max_message_bytes": protocol::MAX_MESSAGE_BYTES,
                "state_interval": protocol::STATE_INTERVAL,
                "command_ramp": COMMAND_RAMP,
            },
        }))
    }

    /// The try, once started.
    pub fn session(&self) -> Option<&Session> {
        self.session.as_ref()
    }

    /// Starts a try: the preset's own giver and friction unless given; replies `scene` (or
    /// `error`, the running try going on).
    fn start(
        &mut self,
        preset: Option<String>,
        giver: Option<String>,
        friction: Option<String>,
        mu: Option<f64>,
        speed: Option<f64>,
        now: Instant,
    ) -> Vec<String> {
        let preset = preset.unwrap_or_else(|| self.settings.preset.clone());
        let own = presets::find(&preset).and_then(|p| {
            let src = Source {
                origin: Origin::Preset(p.name.to_owned()),
                text: p.text.to_owned(),
            };
            load(src, &[]).ok()
        });
        let (own_giver, own_friction, own_mu) = match &own {
            Some(l) => {
                let s = &l.scenario;
                let giver = serde_json::to_value(s.giver.strategy)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_default();
                let friction = serde_json::to_value(s.contact.friction)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_default();
                (giver, friction, s.contact.mu)
            }
            None => (String::new(), String::new(), f64::NAN),
        };
        let settings = Settings {
            preset,
            giver: giver.unwrap_or(own_giver),
            friction: friction.unwrap_or(own_friction),
            mu: mu.unwrap_or(own_mu),
            speed: speed.unwrap_or(self.settings.speed),
        };
        match Session::start(settings.clone(), now) {
            Ok(s) => {
                let scene = reply(s.scene_message());
                self.settings = settings;
                self.session = Some(s);
                self.reported = false;
                vec![scene]
            }
            Err(e) => vec![error_reply(format!("cannot start: {e}"))],
        }
    }

    /// Acts on a text message received at `now`; returns the replies.
    pub fn handle(&mut self, text: &str, now: Instant) -> Vec<String> {
        if !self.rate.take(now) {
            if self.rate.warned {
                return Vec::new();
            }
            self.rate.warned = true;
            return vec![error_reply(format!(
                "more than {} messages a second: the ones beyond are ignored",
                protocol::MAX_MESSAGES_PER_SECOND
            ))];
        }
        let message = match protocol::parse(text) {
            Ok(m) => m,
            Err(e) => return vec![error_reply(e)],
        };
        if let ClientMessage::Start {
            preset,
            giver,
            friction,
            mu,
            speed,
        } = message
        {
            return self.start(preset, giver, friction, mu, speed, now);
        }
        let Some(session) = self.session.as_mut() else {
            return vec![error_reply("no try is running: send start first")];
        };
        match message {
            ClientMessage::Start { .. } => Vec::new(),
            ClientMessage::Command { load, grip_force } => {
                match session.command(load, grip_force) {
                    Ok(()) => Vec::new(),
                    Err(e) => vec![error_reply(e)],
                }
            }
            ClientMessage::Pause | ClientMessage::Resume => {
                session.set_paused(message == ClientMessage::Pause, now);
                vec![reply(json!({"type": "paused", "paused": session.paused()}))]
            }
            ClientMessage::Skip => {
                session.skip_to_contact(now);
                let mut out: Vec<String> = session
                    .take_event_messages()
                    .into_iter()
                    .map(reply)
                    .collect();
                out.extend(session.state_message().map(reply));
                out
            }
            ClientMessage::Save => {
                self.saved += 1;
                vec![reply(session.save_message(self.saved))]
            }
        }
    }

    /// Advances the try to the wall clock at `now`; returns the events, the state when time
    /// advanced and, once, the outcome.
    pub fn tick(&mut self, now: Instant) -> Vec<String> {
        let Some(session) = self.session.as_mut() else {
            return Vec::new();
        };
        let before = session.time();
        session.tick(now);
        let mut out: Vec<String> = session
            .take_event_messages()
            .into_iter()
            .map(reply)
            .collect();
        if session.time() > before {
            out.extend(session.state_message().map(reply));
        }
        if let (Some(f), false) = (session.finish(), self.reported) {
            self.reported = true;
            out.push(reply(json!({
                "type": "outcome",
                "outcome": f.outcome,
                "t": f.time,
                "giver_release_time": f.giver_release_time,
                "error": f.error,
            })));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn settings(preset: &str) -> Settings {
        Settings {
            preset: preset.into(),
            giver: "receiver-initiated".into(),
            friction: "ideal".into(),
            mu: 1.0,
            speed: 1.0,
        }
    }

    /// The robot receiver's ramp μ_r = 0.16 kg/s from t_start = 6.5 s until 7.1 s (past the
    /// giver's release), then eased to the object's 0.08 kg by 7.4 s, as a person would [kg].
    pub(crate) fn robot_like_load(t: f64) -> f64 {
        if t < 7.1 {
            (0.16 * (t - 6.5)).max(0.0)
        } else {
            let peak = 0.16 * 0.6;
            peak + (0.08 - peak) * ((t - 7.1) / 0.3).min(1.0)
        }
    }

    /// The robot receiver's ramp (f_init, then μ_r = 0.16 kg/s and ε_r = 50 from t_start) as
    /// commands every 20 ms, run to the end in chunks.
    fn ramp_try(preset: &str) -> Session {
        let t0 = Instant::now();
        let mut s = Session::start(settings(preset), t0).expect("starts");
        let mut t: f64 = 0.0;
        while s.finish().is_none() {
            t += 0.02;
            let load = robot_like_load(t);
            s.command(Some(load), Some(50.0 * load + 0.5))
                .expect("valid");
            s.advance(t);
        }
        s
    }

    #[test]
    fn a_ramp_like_the_robots_hands_over_and_replays_from_its_recording() {
        let s = ramp_try("fig1");
        let f = s.finish().expect("finished").clone();
        assert_eq!(f.outcome, Some("handed_over"), "{f:?}");
        let release = f.giver_release_time.expect("released");
        assert!((6.9..7.3).contains(&release), "release at {release}");
        // The recording replays to the same run: its rows are exactly what the receiver did.
        let recording = s.recording().expect("recording").clone();
        // One row at least for each of the 44 changed commands from 6.52 s to 7.4 s.
        assert!(
            recording.rows().len() >= 45,
            "{} rows",
            recording.rows().len()
        );
        let mut scenario = s.scenario.clone();
        scenario.receiver.recording_data = Some(Arc::new(
            Recording::parse(&recording.to_csv()).expect("parses back"),
        ));
        let mut replay = scenario.build().expect("builds");
        let report = replay.run(&mut handover::sim::NoObserver);
        let m = RunMetrics::of(&replay, &report);
        assert_eq!(m.outcome.map(|o| o.name()), Some("handed_over"));
        let replayed = m.giver_release_time.expect("released");
        assert!(
            (replayed - release).abs() < 1e-6,
            "release {release} live, {replayed} replayed"
        );
    }

    #[test]
    fn commands_out_of_range_are_refused_and_the_clock_paces() {
        let t0 = Instant::now();
        let mut s = Session::start(settings("fig1"), t0).expect("starts");
        assert!(s.command(Some(f64::NAN), None).is_err());
        assert!(s.command(Some(-0.1), None).is_err());
        assert!(s.command(None, Some(MAX_GRIP_FORCE * 2.0)).is_err());
        s.tick(t0 + Duration::from_millis(100));
        assert!((s.time() - 0.1).abs() < 1e-9, "{}", s.time());
        s.set_paused(true, t0 + Duration::from_millis(100));
        s.tick(t0 + Duration::from_millis(500));
        assert!((s.time() - 0.1).abs() < 1e-9);
        s.set_paused(false, t0 + Duration::from_millis(500));
        s.tick(t0 + Duration::from_millis(550));
        assert!((s.time() - 0.15).abs() < 1e-9, "{}", s.time());
        // Far behind the wall clock: one chunk at most.
        s.tick(t0 + Duration::from_secs(100));
        assert!((s.time() - 0.15 - MAX_CHUNK).abs() < 1e-9, "{}", s.time());
        s.skip_to_contact(t0 + Duration::from_secs(100));
        assert_eq!(s.time(), 5.5);
    }

    #[test]
    fn bad_messages_get_an_error_and_the_try_goes_on() {
        let t0 = Instant::now();
        let mut c = Connection::new("fig1", t0);
        assert!(c.handle(r#"{"type":"pause"}"#, t0)[0].contains("send start first"));
        let scene = c.handle(r#"{"type":"start"}"#, t0);
        assert!(scene[0].contains("\"type\":\"scene\""), "{scene:?}");
        for (bad, says) in [
            (r#"{"type":"start","preset":"one-hand"}"#, "preset"),
            (
                r#"{"type":"start","preset":"nope"}"#,
                "preset = \\\"nope\\\"",
            ),
            (r#"{"type":"start","mu":-1}"#, "mu = -1"),
            (r#"{"type":"start","friction":"glue"}"#, "friction"),
            (r#"{"type":"command","load":1e9}"#, "load = 1000000000"),
            ("{", "cannot read the message"),
        ] {
            let r = c.handle(bad, t0);
            assert!(
                r[0].contains("\"type\":\"error\"") && r[0].contains(says),
                "{bad}: {r:?}"
            );
        }
        assert_eq!(c.session().expect("running").settings.preset, "fig1");
        // Over the rate: one error, then silence.
        let later = t0 + Duration::from_secs(5);
        let replies: Vec<Vec<String>> = (0..300)
            .map(|_| c.handle(r#"{"type":"command","load":0.01}"#, later))
            .collect();
        let errors = replies.iter().filter(|r| !r.is_empty()).count();
        assert_eq!(errors, 1);
    }
}
