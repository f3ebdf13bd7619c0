//! Stage 5, resolve: after a located event the strategies' guards are applied and the contact
//! modes made consistent by the [`ContactLaw`] (one-at-a-time repair: tension → separated,
//! cone → sliding, slip stop → rolling, penetration in front of the face while approaching →
//! impact; if that cycles, a search over the combinations of the touching contacts' modes, at
//! once when the repair would repeat a switch); at a time event the time events apply and are
//! resolved in turn.

use super::event::{EventKind, SimError};
use super::locate::StepEnd;
use super::{publish, time_events, Simulation};
use crate::contact::law::{GAP_TOLERANCE, IMPULSE_TOLERANCE, SLIP_SLACK, SPEED_TOLERANCE};
use crate::contact::{ContactLaw, ContactReading, ModeReason};
use crate::dynamics;
use crate::dynamics::contact::clearance;
use crate::model::{Hand, FINGERS};
use crate::state::{ContactMode, SlipDirection};

/// Rounds of one-at-a-time repair before the search over mode combinations.
const REPAIR_ROUNDS: usize = 32;

/// The events of the step's end; returns whether the vector field changed.
pub(super) fn at_step_end(sim: &mut Simulation, end: &StepEnd) -> Result<bool, SimError> {
    let mut changed = false;
    if end.crossing {
        changed |= modes(sim)?;
    }
    if end.at_time_event {
        changed |= time_events::apply(sim)?;
        changed |= modes(sim)?;
    }
    Ok(changed)
}

/// Applies the strategy guards that are negative and makes the contact modes consistent.
/// Returns whether anything changed.
pub(super) fn modes(sim: &mut Simulation) -> Result<bool, SimError> {
    let mut changed = strategy_guards(sim)?;
    let mut repair = Repair::from(sim);
    for _ in 0..REPAIR_ROUNDS {
        changed |= features(sim)?;
        match violation(sim)? {
            None => {
                if driven_resting_contact(sim)? {
                    // A separated contact at zero gap, not approaching after an impact, that the
                    // others drive into its face: a resting contact, not another impact. Its mode
                    // (and the others') by the search; where none is consistent the state stays
                    // as repaired (the run's event budgets bound what follows).
                    let repaired = sim.data.state;
                    if search(sim).is_err() {
                        sim.data.state = repaired;
                    } else {
                        changed = true;
                    }
                }
                report_overlaps(sim);
                return Ok(changed);
            }
            Some((i, _, ModeReason::Impact)) => {
                impact(sim, i)?;
                repair = Repair::from(sim);
                changed = true;
            }
            Some((i, to, reason)) => {
                if repair.repeats(sim.data.state.modes, i, to) {
                    // The repair would go round the same switches again (a contact at its cone
                    // whose slip decelerates, say): undo them and search the combinations.
                    repair.undo(sim);
                    search(sim)?;
                    return Ok(true);
                }
                switch(sim, i, to, reason);
                let (model, state) = (&sim.model, &mut sim.data.state);
                if to == ContactMode::Rolling {
                    dynamics::project(model, state)?;
                } else {
                    dynamics::project_velocity(model, state)?;
                }
                changed = true;
            }
        }
    }
    // The one-at-a-time repair cycles: search the combinations.
    search(sim)?;
    Ok(true)
}

/// The one-at-a-time repair of one instant since its last impact (or its start): the run state
/// it started from, and the switches it made, each with the modes it was made from.
struct Repair {
    state: crate::state::State,
    slip_armed: [bool; FINGERS],
    events: usize,
    switches: [([ContactMode; FINGERS], usize, ContactMode); REPAIR_ROUNDS],
    count: usize,
}

impl Repair {
    /// A repair starting from the current run state.
    fn from(sim: &Simulation) -> Self {
        let d = &sim.data;
        Repair {
            state: d.state,
            slip_armed: d.slip_armed,
            events: d.events.len(),
            switches: [([ContactMode::Rolling; FINGERS], 0, ContactMode::Rolling); REPAIR_ROUNDS],
            count: 0,
        }
    }

    /// Records the switch of contact `i` to `to` from the modes `modes`; true when this repair
    /// already made that switch from those modes: the repair, a deterministic function of the
    /// modes and the state (which its switches change only by round-off), is cycling.
    fn repeats(&mut self, modes: [ContactMode; FINGERS], i: usize, to: ContactMode) -> bool {
        let switch = (modes, i, to);
        if self.switches[..self.count].contains(&switch) {
            return true;
        }
        if self.count < REPAIR_ROUNDS {
            self.switches[self.count] = switch;
            self.count += 1;
        }
        false
    }

    /// Restores the run state the repair started from and drops the events it logged.
    fn undo(&self, sim: &mut Simulation) {
        let d = &mut sim.data;
        d.state = self.state;
        d.slip_armed = self.slip_armed;
        let logged = d.events.len() - self.events;
        d.events.truncate(self.events);
        d.stats.events -= logged as u64;
    }
}

/// Whether an unlocked separated contact on its face, at zero gap and at rest along the normal
/// (neither approaching nor moving apart), is driven into the face (the law's separated mode
/// inconsistent there).
fn driven_resting_contact(sim: &mut Simulation) -> Result<bool, SimError> {
    let law = sim.law();
    let st = sim.data.state;
    let (_, _, c) = dynamics::state_stage(&sim.model, &st);
    let at_rest = |i: usize| {
        !st.locked[i]
            && st.modes[i] == ContactMode::Separated
            && c[i].gap.abs() <= GAP_TOLERANCE
            && c[i].approach_velocity.abs() <= SPEED_TOLERANCE
    };
    if !(0..FINGERS).any(at_rest) {
        return Ok(false);
    }
    let s = sim.evaluate_now()?;
    Ok((0..FINGERS).any(|i| {
        at_rest(i)
            && !law.consistent(
                ContactMode::Separated,
                &ContactReading::of(&s.evaluation, i),
            )
    }))
}

/// The strategies' guards that are negative: their phase changes.
fn strategy_guards(sim: &mut Simulation) -> Result<bool, SimError> {
    let mut changed = false;
    let s = sim.evaluate_now()?;
    for hand in Hand::ALL {
        let d = &mut sim.data;
        let out = s.control[hand.index()];
        let fired = d
            .strategy(hand)
            .and_then(|g| g.guard(&out))
            .is_some_and(|g| g < 0.0);
        if !fired {
            continue;
        }
        let m = d.measurement(hand);
        // A strategy acting on its guard changes its guards even without a phase change.
        changed = true;
        if let Some(Some(p)) = d.with_strategy(hand, |g, c| g.on_guard(c, &m, &out)) {
            let t = sim.data.state.time;
            sim.data.note_phase(hand, p, t);
            publish::log(sim, EventKind::Phase(p));
            changed = true;
        }
    }
    Ok(changed)
}

/// The first contact (by finger) whose mode the law rejects, with the mode it must take.
fn violation(sim: &mut Simulation) -> Result<Option<(usize, ContactMode, ModeReason)>, SimError> {
    let s = sim.evaluate_now()?;
    let law = sim.law();
    let d = &sim.data;
    Ok((0..FINGERS).find_map(|i| {
        let reading = ContactReading::of(&s.evaluation, i);
        law.violation(
            d.state.modes[i],
            d.slip_armed[i],
            d.state.locked[i],
            &reading,
        )
        .map(|(to, reason)| (i, to, reason))
    }))
}

/// Moves each touching contact whose margin on its feature went negative (it passed the end of
/// its edge, or its vertex → tip direction reached an adjacent edge's normal) onto the next
/// feature, with its rolling constant taken anew there, and logs it. The switch is geometrically
/// continuous (the same normal, gap and rows at zero margin): no impulse, only the projection of
/// the round-off. Returns whether a contact switched.
fn features(sim: &mut Simulation) -> Result<bool, SimError> {
    let mut changed = false;
    // A contact passes at most a vertex and the edge after it at one instant.
    for _ in 0..2 * FINGERS {
        let st = sim.data.state;
        let (_, _, c) = dynamics::state_stage(&sim.model, &st);
        let shape = &sim.model.object.shape;
        let passed = (0..FINGERS).find(|&i| {
            st.modes[i].touching()
                && dynamics::feature_margin(shape, st.features[i], &c[i].tip_in_object) < 0.0
        });
        let Some(i) = passed else {
            return Ok(changed);
        };
        let from = st.features[i];
        let to = dynamics::next_feature(shape, from, &c[i].tip_in_object);
        let d = &mut sim.data;
        d.state.features[i] = to;
        if st.modes[i] == ContactMode::Rolling {
            let (_, _, c) = dynamics::state_stage(&sim.model, &d.state);
            d.state.rolling_reference[i] = c[i].rolling_coordinate;
        }
        dynamics::project(&sim.model, &mut d.state)?;
        publish::log(
            sim,
            EventKind::Feature {
                finger: i,
                from,
                to,
                mode: st.modes[i],
            },
        );
        changed = true;
    }
    Ok(changed)
}

/// Sets contact `i` to mode `to` and logs it; a contact that starts touching takes the feature
/// nearest its tip.
fn switch(sim: &mut Simulation, i: usize, to: ContactMode, reason: ModeReason) {
    let d = &mut sim.data;
    let from = d.state.modes[i];
    if to.touching() && !from.touching() {
        let (_, _, c) = dynamics::state_stage(&sim.model, &d.state);
        d.state.features[i] = c[i].feature;
    }
    d.state.modes[i] = to;
    d.slip_armed[i] = false;
    if to == ContactMode::Rolling {
        let (_, _, c) = dynamics::state_stage(&sim.model, &d.state);
        d.state.rolling_reference[i] = c[i].rolling_coordinate;
    }
    publish::log(
        sim,
        EventKind::Contact {
            finger: i,
            from,
            to,
            reason,
        },
    );
}

/// An inelastic impact of the separated fingertip `i` on its face, solved as the linear
/// complementarity problem it is: every contact taking part (the striking one and those that
/// touch) either takes a non-negative normal impulse and ends at zero approach velocity, or takes
/// none and ends not approaching (it separates). The active sets are tried fewest releases first
/// (all contacts active first: the plastic impact of the striking tip with every touching
/// contact held); the impulses bring each active contact's relative velocity to zero, and under
/// Coulomb friction a striking impulse outside the cone makes it a sliding impact (normal
/// impulse P with μ P against the slip) instead. When no active set with the striking contact
/// is consistent, its approach is below the law's speed tolerance (a resting contact, not an
/// impact): the modes are chosen by the search over combinations instead.
fn impact(sim: &mut Simulation, i: usize) -> Result<(), SimError> {
    let original = sim.data.state;
    let (_, _, c) = dynamics::state_stage(&sim.model, &original);
    let slip = c[i].slip_velocity;
    sim.data.state.features[i] = c[i].feature;
    sim.data.state.modes[i] = ContactMode::Rolling;
    sim.data.state.rolling_reference[i] = c[i].rolling_coordinate;
    dynamics::project_position(&sim.model, &mut sim.data.state)?;
    let positioned = sim.data.state;
    // The touching contacts that may release (at most three: subsets by bit mask).
    let mut others = [0usize; FINGERS];
    let mut count = 0;
    for j in 0..FINGERS {
        if j != i && !original.locked[j] && original.modes[j].touching() {
            others[count] = j;
            count += 1;
        }
    }
    for releases in 0..=count {
        for mask in 0u32..(1 << count) {
            if mask.count_ones() as usize != releases {
                continue;
            }
            let released = |j: usize| (0..count).any(|k| mask & (1 << k) != 0 && others[k] == j);
            if let Some(solution) = impact_with(sim, i, slip, &positioned, &released)? {
                commit_impact(sim, i, &original, slip, solution, &released);
                return Ok(());
            }
        }
    }
    // No active set takes the strike with non-negative impulses: the modes by the search over
    // combinations (a resting contact), or the run stops saying so.
    sim.data.state = original;
    search(sim).map_err(|_| SimError::UnresolvableImpact {
        time: original.time,
        finger: i,
        approach_velocity: c[i].approach_velocity,
    })
}

/// The impact of contact `i` with the contacts `released` separated: the resolved state and the
/// striking contact's impulses, or None when an active contact would pull or a released one
/// would still approach.
fn impact_with(
    sim: &mut Simulation,
    i: usize,
    slip: f64,
    positioned: &crate::state::State,
    released: &dyn Fn(usize) -> bool,
) -> Result<Option<ImpactSolution>, SimError> {
    let mut state = *positioned;
    for j in 0..FINGERS {
        if released(j) {
            state.modes[j] = ContactMode::Separated;
        }
    }
    let before = state;
    let (mut normal, mut tangential) = dynamics::project_velocity(&sim.model, &mut state)?;
    let mut sliding = None;
    if tangential[i].abs() > sim.model.friction.mu() * normal[i] && normal[i] > 0.0 {
        let dir = SlipDirection::of(slip);
        state = before;
        state.modes[i] = ContactMode::Sliding(dir);
        (normal, tangential) = dynamics::project_velocity(&sim.model, &mut state)?;
        sliding = Some(dir);
    }
    let (_, _, c) = dynamics::state_stage(&sim.model, &state);
    let holds = (0..FINGERS).all(|j| {
        if released(j) {
            c[j].approach_velocity <= SPEED_TOLERANCE
        } else if state.modes[j].touching() && !state.locked[j] {
            normal[j] >= -IMPULSE_TOLERANCE
        } else {
            true
        }
    });
    Ok(holds.then_some(ImpactSolution {
        state,
        sliding,
        normal: normal[i],
        tangential: tangential[i],
    }))
}

/// A consistent impact: the state after it, the striking contact's slip direction if it slides,
/// and its normal and tangential impulses [N·s].
struct ImpactSolution {
    state: crate::state::State,
    sliding: Option<SlipDirection>,
    normal: f64,
    tangential: f64,
}

/// Applies a consistent impact and logs its mode changes and impulse.
fn commit_impact(
    sim: &mut Simulation,
    i: usize,
    original: &crate::state::State,
    slip: f64,
    solution: ImpactSolution,
    released: &dyn Fn(usize) -> bool,
) {
    sim.data.state = *original;
    switch(sim, i, ContactMode::Rolling, ModeReason::Impact);
    if let Some(dir) = solution.sliding {
        switch(sim, i, ContactMode::Sliding(dir), ModeReason::Impact);
    }
    for j in 0..FINGERS {
        if released(j) {
            switch(sim, j, ContactMode::Separated, ModeReason::Tension);
        }
    }
    sim.data.state = solution.state;
    if let Some(dir) = solution.sliding {
        // The slip is under way: its stop is a zero crossing of the slip velocity.
        sim.data.slip_armed[i] = dir.sign() * slip > SLIP_SLACK;
    }
    publish::log(
        sim,
        EventKind::Impact {
            finger: i,
            normal_impulse: solution.normal,
            tangential_impulse: solution.tangential,
        },
    );
}

/// Searches the combinations of modes of the contacts that touch or are at zero gap, fewest
/// changes first, for one that is consistent; applies and logs it.
fn search(sim: &mut Simulation) -> Result<(), SimError> {
    let law = sim.law();
    let original = sim.data.state;
    let (_, _, c) = dynamics::state_stage(&sim.model, &original);
    let free: [bool; FINGERS] =
        std::array::from_fn(|i| law.searchable(original.modes[i], original.locked[i], &c[i]));
    let options = law.modes();
    let n = options.len();
    let combos = n.pow(FINGERS as u32);
    for changes in 0..=FINGERS {
        for code in 0..combos {
            let mut modes = original.modes;
            let mut k = code;
            let mut count = 0;
            let mut valid = true;
            for i in 0..FINGERS {
                let m = options[k % n];
                k /= n;
                if !free[i] {
                    valid &= m == options[0];
                    continue;
                }
                if m != original.modes[i] {
                    count += 1;
                    modes[i] = m;
                }
            }
            if !valid || count != changes {
                continue;
            }
            let state = &mut sim.data.state;
            *state = original;
            state.modes = modes;
            for i in 0..FINGERS {
                if modes[i].touching() && !original.modes[i].touching() {
                    state.features[i] = c[i].feature;
                }
                if modes[i] == ContactMode::Rolling && original.modes[i] != ContactMode::Rolling {
                    state.rolling_reference[i] = c[i].rolling_coordinate;
                }
            }
            // A contact may start rolling only without slip; the law is then read at the state
            // projected onto the combination's rows (a tip that still approached its face has
            // its approach taken by the projection, a plastic impact on those rows).
            let slipping = (0..FINGERS).any(|i| {
                modes[i] == ContactMode::Rolling
                    && original.modes[i] != ContactMode::Rolling
                    && c[i].slip_velocity.abs() > SPEED_TOLERANCE
            });
            if slipping || dynamics::project(&sim.model, &mut sim.data.state).is_err() {
                continue;
            }
            if consistent(sim, &law)? {
                let chosen = sim.data.state;
                sim.data.state = original;
                for i in 0..FINGERS {
                    if chosen.modes[i] != original.modes[i] {
                        switch(sim, i, chosen.modes[i], ModeReason::Search);
                    }
                }
                sim.data.state = chosen;
                return Ok(());
            }
        }
    }
    sim.data.state = original;
    Err(SimError::InconsistentModes {
        time: original.time,
    })
}

/// Whether every unlocked contact's current mode is consistent by the law.
fn consistent(sim: &mut Simulation, law: &ContactLaw) -> Result<bool, SimError> {
    let s = sim.evaluate_now()?;
    let state = &sim.data.state;
    Ok((0..FINGERS).all(|i| {
        state.locked[i] || law.consistent(state.modes[i], &ContactReading::of(&s.evaluation, i))
    }))
}

/// Logs, once per episode, each separated fingertip that overlaps the object off its face, and
/// keeps the deepest overlap.
fn report_overlaps(sim: &mut Simulation) {
    let law = sim.law();
    let d = &sim.data;
    let (_, _, c) = dynamics::state_stage(&sim.model, &d.state);
    for i in 0..FINGERS {
        let d = &mut sim.data;
        if d.state.locked[i] || d.state.modes[i].touching() {
            d.overlap_reported[i] = false;
            continue;
        }
        let clear = clearance(&sim.model, i, &c[i]);
        if law.overlaps(clear) {
            d.stats.max_unmodelled_overlap = d.stats.max_unmodelled_overlap.max(-clear);
            if !d.overlap_reported[i] {
                d.overlap_reported[i] = true;
                publish::log(sim, EventKind::Overlap { finger: i });
            }
        } else {
            d.overlap_reported[i] = false;
        }
    }
}
