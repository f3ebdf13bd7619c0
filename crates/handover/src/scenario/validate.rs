//! Validation of a scenario as a table of rules: each key with the rule its value must meet.
//! Every problem is reported, each with its dotted key, its value and what was expected.

use super::{short_number, BehaviourSpec, InvalidValue, Scenario};

/// What a value must be. Every rule also requires a finite number.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    /// v > 0.
    Positive,
    /// v ≥ 0.
    NonNegative,
    /// Any finite number.
    Finite,
    /// Any finite angle.
    Angle,
    /// 0 < v < 1 (a tolerance).
    Tolerance,
}

impl Rule {
    fn holds(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Rule::Positive => v > 0.0,
                Rule::NonNegative => v >= 0.0,
                Rule::Finite => true,
                Rule::Angle => v.abs() <= MAX_ANGLE,
                Rule::Tolerance => v > 0.0 && v < 1.0,
            }
    }

    fn expected(self) -> &'static str {
        match self {
            Rule::Positive => "a positive number",
            Rule::NonNegative => "a number ≥ 0",
            Rule::Finite => "a finite number",
            Rule::Angle => "an angle within ±1000 rad",
            Rule::Tolerance => "a positive number below 1",
        }
    }
}

/// Largest angle accepted [rad]: beyond it the angle's sine and cosine keep no digits of its
/// intent.
const MAX_ANGLE: f64 = 1000.0;

use Rule::{Angle, Finite, NonNegative, Positive, Tolerance};

/// One line of the table: a scalar key, how to read it and its rule; or a group of keys whose
/// rules depend on other values (indexed keys, optional keys, orderings).
enum Entry {
    Key(&'static str, fn(&Scenario) -> f64, Rule),
    Group(fn(&Scenario, &mut Report)),
}

use Entry::{Group, Key};

/// The rules, in the order of the schema (the order in which problems are reported).
const RULES: &[Entry] = &[
    Key("object.mass", |s| s.object.mass, Positive),
    Group(width),
    Key("object.height", |s| s.object.height, Positive),
    Group(vertices),
    Key("object.inertia", |s| s.object.inertia, Positive),
    Group(pose),
    Group(links),
    Key("fingers.tip_radius", |s| s.fingers.tip_radius, Positive),
    Group(spacings),
    Key("contact.mu", |s| s.contact.mu, NonNegative),
    Key("controller.damping", |s| s.controller.damping, NonNegative),
    Key(
        "controller.tangential_gain",
        |s| s.controller.tangential_gain,
        Positive,
    ),
    Group(real_hand),
    Key("giver.grip_force", |s| s.giver.grip_force, Positive),
    Key("giver.estimator_gain", |s| s.giver.estimator_gain, Positive),
    Key(
        "giver.initial_estimate",
        |s| s.giver.initial_estimate,
        Finite,
    ),
    Key("giver.grip_slope", |s| s.giver.grip_slope, NonNegative),
    Key("giver.final_grip", |s| s.giver.final_grip, NonNegative),
    Key("giver.release_load", |s| s.giver.release_load, Finite),
    Key("giver.release_grip", |s| s.giver.release_grip, NonNegative),
    Key("giver.open_distance", |s| s.giver.open_distance, Positive),
    Key("giver.open_stiffness", |s| s.giver.open_stiffness, Positive),
    Key("giver.open_damping", |s| s.giver.open_damping, NonNegative),
    Key(
        "receiver.initial_grip",
        |s| s.receiver.initial_grip,
        NonNegative,
    ),
    Key(
        "receiver.grip_slope",
        |s| s.receiver.grip_slope,
        NonNegative,
    ),
    Key("receiver.load_rate", |s| s.receiver.load_rate, Positive),
    Group(load_cap),
    Key(
        "receiver.grip_force",
        |s| s.receiver.grip_force,
        NonNegative,
    ),
    Key(
        "receiver.estimator_gain",
        |s| s.receiver.estimator_gain,
        Positive,
    ),
    Key(
        "receiver.initial_estimate",
        |s| s.receiver.initial_estimate,
        Finite,
    ),
    Key(
        "receiver.cue_threshold",
        |s| s.receiver.cue_threshold,
        Positive,
    ),
    Key("receiver.cue_window", |s| s.receiver.cue_window, Positive),
    Key("receiver.delay", |s| s.receiver.delay, NonNegative),
    Key("receiver.slow_factor", |s| s.receiver.slow_factor, Positive),
    Key("receiver.pause_load", |s| s.receiver.pause_load, Positive),
    Key(
        "receiver.pause_duration",
        |s| s.receiver.pause_duration,
        NonNegative,
    ),
    Key("receiver.noise", |s| s.receiver.noise, NonNegative),
    Key(
        "receiver.noise_interval",
        |s| s.receiver.noise_interval,
        Positive,
    ),
    Group(placements),
    Key("timeline.end", |s| s.timeline.end, Positive),
    Key(
        "timeline.receiver_contact",
        |s| s.timeline.receiver_contact,
        NonNegative,
    ),
    Group(transfer_start),
    Group(recording),
    Key(
        "timeline.transfer_duration",
        |s| s.timeline.transfer_duration,
        Positive,
    ),
    Key(
        "simulation.relative_tolerance",
        |s| s.simulation.relative_tolerance,
        Tolerance,
    ),
    Key(
        "simulation.position_tolerance",
        |s| s.simulation.position_tolerance,
        Tolerance,
    ),
    Key(
        "simulation.velocity_tolerance",
        |s| s.simulation.velocity_tolerance,
        Tolerance,
    ),
    Key("simulation.max_step", |s| s.simulation.max_step, Positive),
    Key(
        "simulation.event_tolerance",
        |s| s.simulation.event_tolerance,
        Positive,
    ),
    Key(
        "simulation.record_interval",
        |s| s.simulation.record_interval,
        Positive,
    ),
    Key(
        "simulation.settle_speed",
        |s| s.simulation.settle_speed,
        Positive,
    ),
    Key(
        "simulation.drop_distance",
        |s| s.simulation.drop_distance,
        Positive,
    ),
    Key(
        "simulation.violation_limit",
        |s| s.simulation.violation_limit,
        Positive,
    ),
    Key(
        "simulation.max_events",
        |s| s.simulation.max_events,
        Positive,
    ),
    Key(
        "simulation.max_events_per_second",
        |s| s.simulation.max_events_per_second,
        Positive,
    ),
    Key("simulation.max_steps", |s| s.simulation.max_steps, Positive),
    Key("simulation.max_rows", |s| s.simulation.max_rows, Positive),
    Group(finishes),
];

/// `v` to 6 significant digits (a bound as a message shows it).
fn rounded(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(5 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// The problems found so far.
struct Report(Vec<InvalidValue>);

impl Report {
    /// Records `key` = `value` unless it is finite and `ok`.
    fn check(&mut self, key: String, value: f64, ok: bool, expected: impl Into<String>) {
        if !ok || !value.is_finite() {
            self.0.push(InvalidValue {
                key,
                value: short_number(value),
                expected: expected.into(),
            });
        }
    }

    fn rule(&mut self, key: String, value: f64, rule: Rule) {
        self.check(key, value, rule.holds(value), rule.expected());
    }
}

fn pose(s: &Scenario, r: &mut Report) {
    for (k, v) in s.object.pose.iter().enumerate() {
        r.rule(format!("object.pose[{k}]"), *v, Finite);
    }
}

fn links(s: &Scenario, r: &mut Report) {
    for (j, link) in s.fingers.links.iter().enumerate() {
        let key = |n: &str| format!("fingers.links[{j}].{n}");
        r.rule(key("length"), link.length, Positive);
        r.rule(key("mass"), link.mass, Positive);
        r.rule(key("inertia"), link.inertia, Positive);
        r.check(
            key("com_offset"),
            link.com_offset,
            (0.0..=link.length).contains(&link.com_offset),
            "a distance between 0 and the link's length",
        );
    }
}

/// The sampled controller, its sensors, motors and model errors.
fn real_hand(s: &Scenario, r: &mut Report) {
    let period = s.controller.period;
    if let Some(p) = period {
        r.rule("controller.period".into(), p, Positive);
    }
    let e = &s.controller.model_error;
    for (key, v) in [
        ("link_mass", e.link_mass),
        ("link_length", e.link_length),
        ("tip_radius", e.tip_radius),
    ] {
        r.check(
            format!("controller.model_error.{key}"),
            v,
            v > -1.0,
            "a relative error above -1",
        );
    }
    let n = &s.sensing;
    let defaults = super::SensingSpec::default();
    for (key, v, rule, default) in [
        (
            "encoder_resolution",
            n.encoder_resolution,
            NonNegative,
            defaults.encoder_resolution,
        ),
        (
            "angle_noise",
            n.angle_noise,
            NonNegative,
            defaults.angle_noise,
        ),
        ("rate_noise", n.rate_noise, NonNegative, defaults.rate_noise),
        ("cutoff", n.cutoff, Positive, defaults.cutoff),
        ("delay", n.delay, NonNegative, defaults.delay),
    ] {
        let key = format!("sensing.{key}");
        if !rule.holds(v) {
            r.rule(key, v, rule);
        } else if period.is_none() && v != default {
            r.check(
                key,
                v,
                false,
                format!(
                    "{} unless controller.period is set (the sensors are read at control instants)",
                    short_number(default)
                ),
            );
        }
    }
    if period.is_none() && n.rate != defaults.rate {
        r.0.push(InvalidValue {
            key: "sensing.rate".into(),
            value: "\"differentiated\"".into(),
            expected: "\"measured\" unless controller.period is set (rates are differentiated \
                       between control instants)"
                .into(),
        });
    }
    if let Some(p) = period.filter(|p| p.is_finite() && *p > 0.0) {
        let d = n.delay;
        let periods = d / p;
        if d.is_finite() && d >= 0.0 {
            r.check(
                "sensing.delay".into(),
                d,
                (periods - periods.round()).abs() <= 1e-6 * periods.max(1.0)
                    && periods.round() <= crate::control::sampled::MAX_DELAY_SAMPLES as f64,
                format!(
                    "a whole number of control periods (controller.period = {} s), at most {}",
                    short_number(p),
                    crate::control::sampled::MAX_DELAY_SAMPLES
                ),
            );
        }
    }
    let a = &s.actuation;
    match a.torque_limit {
        Some(super::TorqueLimitSpec::All(v)) => {
            r.rule("actuation.torque_limit".into(), v, Positive)
        }
        Some(super::TorqueLimitSpec::PerJoint(v)) => {
            for (j, v) in v.iter().enumerate() {
                r.rule(format!("actuation.torque_limit[{j}]"), *v, Positive);
            }
        }
        None => {}
    }
    if let Some(tau) = a.motor_time_constant {
        r.check(
            "actuation.motor_time_constant".into(),
            tau,
            tau.is_finite() && tau > 0.0 && period.is_some(),
            if period.is_some() {
                "a positive number of seconds"
            } else {
                "no value unless controller.period is set (the lag acts between control instants)"
            },
        );
    }
}

fn load_cap(s: &Scenario, r: &mut Report) {
    if let Some(cap) = s.receiver.load_cap {
        r.rule("receiver.load_cap".into(), cap, NonNegative);
    }
}

/// Distances are accepted up to this many reaches of a finger (the sum of its link lengths):
/// beyond, the geometry overflows or no finger could ever reach [-].
const REACHES: f64 = 10.0;

/// A finger's reach: the sum of its link lengths, when they are valid [m].
fn reach(s: &Scenario) -> Option<f64> {
    let l: f64 = s.fingers.links.iter().map(|l| l.length).sum();
    (l.is_finite() && l > 0.0).then_some(l)
}

fn distance(s: &Scenario, r: &mut Report, key: &str, v: f64, positive: bool) {
    let rule = if positive { Positive } else { Finite };
    let Some(reach) = reach(s).filter(|_| rule.holds(v)) else {
        return r.rule(key.into(), v, rule);
    };
    let bound = REACHES * reach;
    r.check(
        key.into(),
        v,
        v.abs() <= bound,
        format!(
            "a distance within {} m (ten reaches of a finger, its links' {} m)",
            short_number(rounded(bound)),
            short_number(rounded(reach))
        ),
    );
}

fn width(s: &Scenario, r: &mut Report) {
    distance(s, r, "object.width", s.object.width, true);
}

/// The vertices as a message shows them: `[[x, y], ...]` in short numbers.
fn vertices_text(v: &[[f64; 2]]) -> String {
    let points: Vec<String> = v
        .iter()
        .map(|p| format!("[{}, {}]", short_number(p[0]), short_number(p[1])))
        .collect();
    format!("[{}]", points.join(", "))
}

fn vertices(s: &Scenario, r: &mut Report) {
    let o = &s.object;
    let Some(v) = &o.vertices else {
        return;
    };
    for (k, p) in v.iter().enumerate() {
        for (j, x) in p.iter().enumerate() {
            distance(s, r, &format!("object.vertices[{k}][{j}]"), *x, false);
        }
    }
    if !v.iter().flatten().all(|x| x.is_finite()) {
        return;
    }
    match crate::model::Polygon::new(v) {
        Err(e) => r.0.push(InvalidValue {
            key: "object.vertices".into(),
            value: vertices_text(v),
            expected: format!(
                "the vertices of a convex polygon with the centre of mass (the origin) strictly \
                 inside: {e}"
            ),
        }),
        Ok(shape) if o.uniform_inertia => {
            let c = shape.centroid();
            let size = shape.extent().0.max(shape.extent().1);
            if c.norm() > 1e-9 * size {
                r.0.push(InvalidValue {
                    key: "object.vertices".into(),
                    value: vertices_text(v),
                    expected: format!(
                        "vertices whose centroid is the origin under object.uniform_inertia = \
                         true (the centre of mass of a uniform object; these put it at [{}, {}] m)",
                        short_number(c.x),
                        short_number(c.y)
                    ),
                });
            }
        }
        Ok(_) => {}
    }
}

/// The placements on a polygon, or on a named edge of the box: each edge must exist and each
/// contact height lie on its edge.
fn edge_placements(s: &Scenario, r: &mut Report) {
    let Some(shape) = s.object.shape() else {
        return;
    };
    let model = crate::model::Model::from(s);
    let hands = [
        ("giver", &s.giver.placements, [0, 1]),
        ("receiver", &s.receiver.placements, [2, 3]),
    ];
    for (hand, placements, fingers) in hands {
        for (k, p) in placements.iter().enumerate() {
            if let Some(e) = p.edge {
                if e >= shape.len() {
                    r.0.push(InvalidValue {
                        key: format!("{hand}.placements[{k}].edge"),
                        value: e.to_string(),
                        expected: format!("an edge of the object, 0 to {}", shape.len() - 1),
                    });
                    continue;
                }
            }
            let edge = crate::placement::placement_edge(&model, fingers[k], p);
            let half = 0.5 * shape.length(edge);
            r.check(
                format!("{hand}.placements[{k}].contact_height"),
                p.contact_height,
                p.contact_height.abs() <= half,
                format!(
                    "a height on edge {edge}, within ±{} m of its midpoint",
                    short_number(half)
                ),
            );
        }
    }
}

fn spacings(s: &Scenario, r: &mut Report) {
    distance(s, r, "fingers.base_spacing", s.fingers.base_spacing, false);
    distance(
        s,
        r,
        "fingers.receiver_height",
        s.fingers.receiver_height,
        false,
    );
}

fn placements(s: &Scenario, r: &mut Report) {
    let on_edges = s.object.vertices.is_some()
        || s.giver
            .placements
            .iter()
            .chain(&s.receiver.placements)
            .any(|p| p.edge.is_some());
    if on_edges {
        edge_placements(s, r);
    } else {
        face_placements(s, r);
    }
    let hands = [
        ("giver", &s.giver.placements, &s.giver.joint_angles),
        ("receiver", &s.receiver.placements, &s.receiver.joint_angles),
    ];
    for (hand, placements, _) in hands {
        for (k, p) in placements.iter().enumerate() {
            r.rule(
                format!("{hand}.placements[{k}].orientation"),
                p.orientation,
                Angle,
            );
        }
    }
    for (hand, _, angles) in hands {
        for (k, a) in angles.iter().flatten().enumerate() {
            for (j, v) in a.iter().enumerate() {
                r.rule(format!("{hand}.joint_angles[{k}][{j}]"), *v, Angle);
            }
        }
    }
}

/// The placements on the box's faces: contact heights within ±h_o/2 (one message on
/// `object.height` when it drops several off the faces).
fn face_placements(s: &Scenario, r: &mut Report) {
    let height = s.object.height;
    let half = 0.5 * height;
    let hands = [
        ("giver", &s.giver.placements, &s.giver.joint_angles),
        ("receiver", &s.receiver.placements, &s.receiver.joint_angles),
    ];
    // The contact heights are checked against a valid height only (an invalid one is reported
    // on its own key); when several fall off the face at once, the height is the one cause.
    let valid_height = height.is_finite() && height > 0.0;
    let off: Vec<f64> = hands
        .iter()
        .flat_map(|(_, p, _)| p.iter())
        .map(|p| p.contact_height)
        .filter(|y| y.is_nan() || y.abs() > half)
        .collect();
    let all_finite = hands
        .iter()
        .flat_map(|(_, p, _)| p.iter())
        .all(|p| p.contact_height.is_finite());
    let one_cause = valid_height && off.len() > 1 && all_finite;
    if one_cause {
        let needed = 2.0
            * hands
                .iter()
                .flat_map(|(_, p, _)| p.iter())
                .map(|p| p.contact_height.abs())
                .fold(0.0, f64::max);
        r.check(
            "object.height".into(),
            height,
            false,
            format!(
                "a height that holds the placements' contact heights on the faces (at least {} m)",
                short_number(rounded(needed))
            ),
        );
    }
    for (hand, placements, _) in hands {
        for (k, p) in placements.iter().enumerate() {
            if valid_height && !one_cause {
                r.check(
                    format!("{hand}.placements[{k}].contact_height"),
                    p.contact_height,
                    p.contact_height.abs() <= half,
                    format!(
                        "a height on the face, within ±h_o/2 = ±{} m",
                        short_number(half)
                    ),
                );
            } else if !valid_height {
                r.rule(
                    format!("{hand}.placements[{k}].contact_height"),
                    p.contact_height,
                    Finite,
                );
            }
        }
    }
}

/// The recorded receiver names its recording.
fn recording(s: &Scenario, r: &mut Report) {
    if s.receiver.behaviour == BehaviourSpec::Recorded {
        let file = s.receiver.recording.as_deref().unwrap_or("");
        if file.trim().is_empty() {
            r.0.push(InvalidValue {
                key: "receiver.recording".into(),
                value: format!("{file:?}"),
                expected: "a CSV file of t [s], load [kg], grip_force [N] (receiver.behaviour = \"recorded\")".into(),
            });
        }
    }
}

fn transfer_start(s: &Scenario, r: &mut Report) {
    let t = &s.timeline;
    r.check(
        "timeline.transfer_start".into(),
        t.transfer_start,
        s.receiver.behaviour == BehaviourSpec::None || t.transfer_start >= t.receiver_contact,
        format!(
            "a time at or after timeline.receiver_contact ({} s)",
            short_number(t.receiver_contact)
        ),
    );
}

/// Runs that can never finish: steps too small to advance time at the end time in floating
/// point, more steps at the largest step size than `simulation.max_steps`, more recorded
/// instants than `simulation.max_rows`. (Checked only when the values themselves are valid.)
fn finishes(s: &Scenario, r: &mut Report) {
    let (end, sim) = (s.timeline.end, &s.simulation);
    let valid = |v: f64| v.is_finite() && v > 0.0;
    if ![
        end,
        sim.max_step,
        sim.record_interval,
        sim.max_steps,
        sim.max_rows,
    ]
    .into_iter()
    .all(valid)
    {
        return;
    }
    if end + sim.max_step == end || sim.max_step < 1e3 * f64::EPSILON * end {
        r.check(
            "simulation.max_step".into(),
            sim.max_step,
            false,
            format!(
                "a step that advances time at timeline.end = {} s in floating point (at least {} s)",
                short_number(end),
                short_number(1e3 * f64::EPSILON * end)
            ),
        );
    } else if end / sim.max_step > sim.max_steps {
        r.check(
            "timeline.end".into(),
            end,
            false,
            format!(
                "an end reachable within simulation.max_steps = {} steps of simulation.max_step = \
                 {} s (at most {} s)",
                short_number(sim.max_steps),
                short_number(sim.max_step),
                short_number(sim.max_steps * sim.max_step)
            ),
        );
    }
    // Every control instant ends a step: more instants than steps can never finish.
    if let Some(p) = s.controller.period.filter(|&p| valid(p)) {
        if end / p > sim.max_steps {
            r.check(
                "controller.period".into(),
                p,
                false,
                format!(
                    "a period of at least {} s: every control instant ends a step, and \
                     simulation.max_steps = {} steps must reach timeline.end = {} s",
                    short_number(end / sim.max_steps),
                    short_number(sim.max_steps),
                    short_number(end)
                ),
            );
        }
    }
    // The ramp-relative cue samples the rise every window / DETECTOR_SAMPLES from t_start on,
    // each sample a time event that ends a step.
    let rc = &s.receiver;
    if rc.cue == super::CueSpec::RampRelative && valid(rc.cue_window) {
        let samples = crate::strategy::cue::DETECTOR_SAMPLES as f64;
        let loading = (end - s.timeline.transfer_start).max(0.0);
        if loading * samples / rc.cue_window > sim.max_steps {
            r.check(
                "receiver.cue_window".into(),
                rc.cue_window,
                false,
                format!(
                    "a window of at least {} s: the cue samples the rise {} times a window from \
                     timeline.transfer_start to timeline.end, within simulation.max_steps = {} \
                     steps",
                    short_number(loading * samples / sim.max_steps),
                    short_number(samples),
                    short_number(sim.max_steps)
                ),
            );
        }
    }
    if end / sim.record_interval > sim.max_rows {
        r.check(
            "simulation.record_interval".into(),
            sim.record_interval,
            false,
            format!(
                "an interval of at least {} s: at most simulation.max_rows = {} rows up to \
                 timeline.end = {} s",
                short_number(end / sim.max_rows),
                short_number(sim.max_rows),
                short_number(end)
            ),
        );
    }
}

impl Scenario {
    /// Checks every value against its rule ([`RULES`]); returns all problems found.
    pub fn validate(&self) -> Result<(), Vec<InvalidValue>> {
        let mut r = Report(Vec::new());
        for entry in RULES {
            match entry {
                Key(key, get, rule) => r.rule((*key).into(), get(self), *rule),
                Group(check) => check(self, &mut r),
            }
        }
        if r.0.is_empty() {
            Ok(())
        } else {
            Err(r.0)
        }
    }
}
