//! Stage 5, resolve: after a located event the strategies' guards are applied and the contact
//! modes made consistent by the [`ContactLaw`] (one-at-a-time repair: tension → separated,
//! cone → sliding, slip stop → rolling, penetration in front of the face while approaching →
//! impact; if that cycles, a search over the combinations of the touching contacts' modes); at
//! a time event the time events apply and are resolved in turn.

use super::event::{EventKind, SimError};
use super::locate::StepEnd;
use super::{publish, time_events, Simulation};
use crate::contact::law::SLIP_SLACK;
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
    for _ in 0..REPAIR_ROUNDS {
        match violation(sim)? {
            None => {
                report_overlaps(sim);
                return Ok(changed);
            }
            Some((i, _, ModeReason::Impact)) => {
                impact(sim, i)?;
                changed = true;
            }
            Some((i, to, reason)) => {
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
        let m = d.state.hand_measurement(hand);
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

/// Sets contact `i` to mode `to` and logs it.
fn switch(sim: &mut Simulation, i: usize, to: ContactMode, reason: ModeReason) {
    let d = &mut sim.data;
    let from = d.state.modes[i];
    d.state.modes[i] = to;
    d.slip_armed[i] = false;
    if to == ContactMode::Rolling {
        let (_, _, c) =
            dynamics::kinematics_stage(&sim.model, &d.state.position, &d.state.velocity);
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

/// An inelastic impact of the separated fingertip `i` on its face: the contact becomes rolling
/// and impulses bring every active contact's relative velocity to zero; under Coulomb friction
/// an impulse outside the cone makes it a sliding impact (normal impulse P with μ P against the
/// slip) instead.
fn impact(sim: &mut Simulation, i: usize) -> Result<(), SimError> {
    let d = &sim.data;
    let (_, _, c) = dynamics::kinematics_stage(&sim.model, &d.state.position, &d.state.velocity);
    let slip = c[i].slip_velocity;
    switch(sim, i, ContactMode::Rolling, ModeReason::Impact);
    dynamics::project_position(&sim.model, &mut sim.data.state)?;
    let before = sim.data.state;
    let (mut normal, mut tangential) = dynamics::project_velocity(&sim.model, &mut sim.data.state)?;
    if tangential[i].abs() > sim.model.friction.mu() * normal[i] && normal[i] > 0.0 {
        let dir = SlipDirection::of(slip);
        sim.data.state = before;
        switch(sim, i, ContactMode::Sliding(dir), ModeReason::Impact);
        (normal, tangential) = dynamics::project_velocity(&sim.model, &mut sim.data.state)?;
        // The slip is under way: its stop is a zero crossing of the slip velocity.
        sim.data.slip_armed[i] = dir.sign() * slip > SLIP_SLACK;
    }
    publish::log(
        sim,
        EventKind::Impact {
            finger: i,
            normal_impulse: normal[i],
            tangential_impulse: tangential[i],
        },
    );
    Ok(())
}

/// Searches the combinations of modes of the contacts that touch or are at zero gap, fewest
/// changes first, for one that is consistent; applies and logs it.
fn search(sim: &mut Simulation) -> Result<(), SimError> {
    let law = sim.law();
    let original = sim.data.state;
    let (_, _, c) = dynamics::kinematics_stage(&sim.model, &original.position, &original.velocity);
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
                if modes[i] == ContactMode::Rolling && original.modes[i] != ContactMode::Rolling {
                    state.rolling_reference[i] = c[i].rolling_coordinate;
                }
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
                dynamics::project(&sim.model, &mut sim.data.state)?;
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
    let (_, _, c) = dynamics::kinematics_stage(&sim.model, &d.state.position, &d.state.velocity);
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
