//! The integration counters of the paper's Fig. 1 run (no recording), per phase: the steps,
//! rejected steps and evaluations up to each phase boundary, and the time of one whole run.
//!
//! ```sh
//! cargo run --release -p handover --example fig1_steps [REPEATS] [--no-phases] [--five]
//!     [--dormand-prince]
//! ```
//!
//! `--no-phases` runs only the timed runs (for an instruction count of whole runs);
//! `--dormand-prince` steps by the Dormand–Prince pairs alone (`simulation.extended_stability =
//! false`), and `--five` by their 5(4) pair alone (`simulation.high_order = false` too).
//!
//! The phases: 0–1.5 s the grasp settling, 1.5–5.5 s holding, 5.5–6.5 s the receiver's
//! approach and grasp, 6.5–7.5 s the transfer and the release, 7.5–12 s the receiver alone.
//! The coasting columns count the opened giver's own steps (`simulation.coast`), from its
//! release to its second finger's sleep.

use handover::scenario::Scenario;
use handover::sim::NoObserver;
use std::time::Instant;

/// Ends of the phases reported [s].
const PHASE_ENDS: [f64; 9] = [1.5, 5.5, 6.5, 7.0, 7.5, 8.0, 9.0, 10.0, 12.0];

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1);
    let five = std::env::args().any(|a| a == "--five");
    let dormand_prince = five || std::env::args().any(|a| a == "--dormand-prince");
    let build = |end: f64| {
        let mut sc = Scenario::default();
        sc.timeline.end = end;
        sc.simulation.high_order = !five;
        sc.simulation.extended_stability = !dormand_prince;
        let mut sim = sc.build().expect("the default scenario builds");
        sim.options.record_interval = None;
        sim
    };
    let phases = !std::env::args().any(|a| a == "--no-phases");
    let mut before = (0, 0, 0, 0, 0);
    if phases {
        println!("phase [s]      steps  rejected  evaluations  coasting: steps  evaluations");
    }
    let mut start = 0.0;
    for end in PHASE_ENDS.into_iter().filter(|_| phases) {
        let mut sim = build(end);
        let st = sim.run(&mut NoObserver).stats;
        println!(
            "{start:>4}–{end:<5} {:>8} {:>9} {:>12} {:>16} {:>12}",
            st.steps - before.0,
            st.rejected - before.1,
            st.evaluations - before.2,
            st.coast_steps - before.3,
            st.coast_evaluations - before.4
        );
        before = (
            st.steps,
            st.rejected,
            st.evaluations,
            st.coast_steps,
            st.coast_evaluations,
        );
        start = end;
    }
    let sim = build(12.0);
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let mut s = sim.clone();
        let clock = Instant::now();
        let report = s.run(&mut NoObserver);
        best = best.min(clock.elapsed().as_secs_f64());
        std::hint::black_box(report);
    }
    let st = sim.clone().run(&mut NoObserver).stats;
    println!(
        "total {} steps, {} rejected, {} evaluations; coasting {} steps, {} evaluations; \
         fastest of {repeats} runs {:.3} ms",
        st.steps,
        st.rejected,
        st.evaluations,
        st.coast_steps,
        st.coast_evaluations,
        best * 1e3
    );
}
