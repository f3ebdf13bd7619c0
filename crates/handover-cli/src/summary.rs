//! The result of a run: the library's [`Summary`] (what `summary.json` holds) and the
//! one-screen summary the tool prints.

pub use handover::scenario::summary::{Final, Summary};

/// The one-screen summary printed at the end of a run.
pub fn screen(summary: &Summary, outputs: &str) -> String {
    let this = summary;
    let time = |t: Option<f64>| t.map_or_else(|| "—".to_owned(), |t| format!("{t:.4} s"));
    let mass = |m: Option<f64>| m.map_or_else(|| "—".to_owned(), |m| format!("{m:.5} kg"));
    let outcome = match (&this.outcome, &this.error) {
        (Some(o), _) => o.name().to_owned(),
        (None, Some(_)) => "failed (see the error below)".to_owned(),
        (None, None) => "failed".to_owned(),
    };
    let angles = this
        .max_force_angle_deg
        .iter()
        .enumerate()
        .map(|(i, a)| match a {
            Some(a) => format!("{}: {a:.2}°", i + 1),
            None => format!("{}: —", i + 1),
        })
        .collect::<Vec<_>>()
        .join("  ");
    let [x, y, theta] = this.final_state.object_pose;
    let mut lines = vec![
        format!("{}: {outcome}", this.name),
        format!(
            "  receiver contact t_0    {}",
            time(this.receiver_contact_time)
        ),
        format!(
            "  transfer start t_start  {}",
            time(this.transfer_start_time)
        ),
        format!(
            "  giver release           {}",
            time(this.giver_release_time)
        ),
        format!("  haptic cue t_b          {}", time(this.receiver_cue_time)),
        format!(
            "  settled                 {}",
            time(this.settle_time).replace('—', "not settled")
        ),
        format!(
            "  end                     {:.4} s ({})",
            this.end_time, this.termination
        ),
        format!(
            "  final mass estimates    giver {}, receiver {} (object {} kg)",
            mass(this.final_state.giver_mass_estimate),
            mass(this.final_state.receiver_mass_estimate),
            this.scenario.object.mass
        ),
        format!(
            "  final object pose       x {x:.5} m, y {y:.5} m, θ {:.3}°",
            theta.to_degrees()
        ),
        format!("  max force angles        {angles}"),
        format!(
            "  constraint violation    {:.2e} m (largest before a projection)",
            this.max_constraint_violation
        ),
        format!(
            "  steps, evaluations      {}, {}",
            this.steps, this.evaluations
        ),
        format!("  wall time               {:.3} s", this.wall_time_s),
        format!("  outputs                 {outputs}"),
    ];
    if this.max_unmodelled_overlap > 0.0 {
        lines.insert(
            lines.len() - 3,
            format!(
                "  unmodelled overlap      {:.2e} m (a separated fingertip inside the object's outline)",
                this.max_unmodelled_overlap
            ),
        );
    }
    lines.join("\n")
}
