//! `handover check`: the paper's equilibrium relations at a scenario's settled states.

use crate::cli::ScenarioArgs;
use crate::error::CliError;
use crate::load::load;
use handover::analysis::{equilibrium_check, CheckError, CheckStage};
use std::fmt::Write;
use std::time::Instant;

/// Relative tolerance of every relation.
pub const TOLERANCE: f64 = 1e-6;

/// The printed report of the stages, and the number of failing relations.
pub fn report(name: &str, stages: &[CheckStage]) -> (String, usize) {
    let mut out = String::new();
    let mut failures = 0;
    let _ = writeln!(
        out,
        "equilibrium check of {name}: residual = |left - right| / largest term, tolerance {TOLERANCE:e}"
    );
    for stage in stages {
        let state = if stage.settled {
            "settled at"
        } else {
            "not settled by its time limit; state at"
        };
        let _ = writeln!(
            out,
            "\n{} ({state} t = {:.3} s, largest speed {:.1e})",
            stage.name, stage.time, stage.speed
        );
        if let Some(note) = &stage.note {
            let _ = writeln!(out, "  {note}");
            continue;
        }
        let _ = writeln!(
            out,
            "  {:<10} {:>17} {:>17} {:>9}  {:<4}  meaning",
            "equation", "left side", "right side", "residual", "ok"
        );
        let mut largest: f64 = 0.0;
        for r in &stage.relations {
            let ok = r.holds(TOLERANCE);
            if !ok {
                failures += 1;
            }
            largest = largest.max(r.residual);
            let _ = writeln!(
                out,
                "  {:<10} {:>17.9e} {:>17.9e} {:>9.1e}  {:<4}  {}",
                r.equation,
                r.lhs,
                r.rhs,
                r.residual,
                if ok { "pass" } else { "FAIL" },
                r.meaning
            );
        }
        let _ = writeln!(out, "  largest residual {largest:.1e}");
    }
    (out, failures)
}

/// Runs `handover check`.
pub fn check(args: &ScenarioArgs) -> Result<(), CliError> {
    let loaded = load(
        crate::load::source(args.scenario.as_deref(), args.preset.as_deref())?,
        &args.set,
    )?;
    loaded.build()?;
    let clock = Instant::now();
    let stages = equilibrium_check(&loaded.scenario).map_err(|e| match e {
        CheckError::Invalid(v) => loaded.invalid(v).into(),
        e => CliError::SimulationFailed(e.to_string()),
    })?;
    let (text, failures) = report(&loaded.scenario.name, &stages);
    print!("{text}");
    let total: usize = stages.iter().map(|s| s.relations.len()).sum();
    println!(
        "\n{} of {total} relations hold ({:.2} s)",
        total - failures,
        clock.elapsed().as_secs_f64()
    );
    let unsettled: Vec<&str> = stages
        .iter()
        .filter(|s| !s.settled)
        .map(|s| s.name.as_str())
        .collect();
    if !unsettled.is_empty() {
        return Err(CliError::CheckFailed(format!(
            "{} did not settle within the stage's settling budget of simulated time; its \
             relations include the remaining motion",
            unsettled.join(", ")
        )));
    }
    if failures > 0 {
        return Err(CliError::CheckFailed(format!(
            "{failures} of {total} relations fail (tolerance {TOLERANCE:e})"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use handover::analysis::Relation;

    #[test]
    fn report_marks_and_counts_failing_relations() {
        let relation = |residual: f64| Relation {
            equation: "(9) i=1".into(),
            meaning: "normal force: grip plus share of the weight",
            lhs: 1.0,
            rhs: 1.0 + residual,
            residual,
        };
        let stage = CheckStage {
            name: "giver alone".into(),
            time: 3.0,
            speed: 1e-12,
            settled: true,
            note: None,
            relations: vec![relation(1e-12), relation(2e-6)],
        };
        let (text, failures) = report("test", &[stage]);
        assert_eq!(failures, 1);
        assert_eq!(text.matches("pass").count(), 1);
        assert_eq!(text.matches("FAIL").count(), 1);
        assert!(text.contains("largest residual 2.0e-6"), "{text}");
    }
}
