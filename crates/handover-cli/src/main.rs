//! The `handover` command-line tool.

use handover::scenario::Scenario;
use handover::sim::NoObserver;

fn main() -> anyhow::Result<()> {
    let scenario = Scenario::default();
    let mut sim = scenario
        .build()
        .map_err(|e| anyhow::anyhow!("invalid scenario: {e:?}"))?;
    let report = sim.run(&mut NoObserver);
    println!(
        "{}: {:?} at t = {:.3} s",
        scenario.name, report.termination, report.end_time
    );
    Ok(())
}
