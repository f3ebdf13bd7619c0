//! The receiver's haptic cue on a mass × transfer-duration grid (the receiver's ramp rate
//! μ_r = m_o / duration): how often Algorithm 2's cue and the ramp-relative cue fire before the
//! giver's release (false cues), miss it, and how late after it they fire.

use handover::scenario::{CueSpec, RateSpec, Scenario};
use handover::sim::NoObserver;

const MASSES: [f64; 5] = [0.05, 0.1, 0.15, 0.2, 0.25];
const DURATIONS: [f64; 4] = [0.3, 0.5, 0.75, 1.0];

#[derive(Debug, Default)]
struct Counts {
    runs: usize,
    false_cues: usize,
    missed: usize,
    delays: Vec<f64>,
    /// Per run: the cue time t_b (∞: none) [s].
    cues: Vec<f64>,
}

impl Counts {
    fn mean_delay(&self) -> f64 {
        self.delays.iter().sum::<f64>() / self.delays.len() as f64
    }
    fn max_delay(&self) -> f64 {
        self.delays.iter().copied().fold(0.0, f64::max)
    }
}

fn grid(cue: CueSpec, configure: impl Fn(&mut Scenario)) -> Counts {
    let mut c = Counts::default();
    for m in MASSES {
        for d in DURATIONS {
            let mut sc = Scenario::default();
            sc.object.mass = m;
            sc.receiver.load_rate = m / d;
            sc.receiver.cue = cue;
            sc.timeline.end = 8.5;
            configure(&mut sc);
            let mut sim = sc.build().expect("the scenario builds");
            sim.options.record_interval = None;
            let report = sim.run(&mut NoObserver);
            assert!(
                !matches!(report.termination, handover::sim::Termination::Failed(_)),
                "m = {m}, duration {d}: {:?}",
                report.termination
            );
            let release = sim.data.giver.release_time;
            let cue_time = sim.data.receiver_strategy().and_then(|r| r.cue_time);
            c.runs += 1;
            c.cues.push(cue_time.unwrap_or(f64::INFINITY));
            match (release, cue_time) {
                (None, Some(_)) => c.false_cues += 1,
                (Some(r), Some(b)) if b < r => c.false_cues += 1,
                (Some(r), Some(b)) => c.delays.push(b - r),
                (Some(_), None) => c.missed += 1,
                (None, None) => panic!("m = {m}, duration {d}: neither release nor cue"),
            }
        }
    }
    c
}

fn report(name: &str, c: &Counts) {
    println!(
        "{name}: {} runs, {} false cues, {} missed, detection delay mean {:.1} ms, max {:.1} ms",
        c.runs,
        c.false_cues,
        c.missed,
        1e3 * c.mean_delay(),
        1e3 * c.max_delay()
    );
}

#[test]
fn the_ramp_relative_cue_has_no_false_cues_where_the_papers_has() {
    let paper = grid(CueSpec::Paper, |_| {});
    let relative = grid(CueSpec::RampRelative, |_| {});
    report("paper", &paper);
    report("ramp-relative", &relative);
    assert!(paper.false_cues > 0, "{paper:?}");
    assert_eq!(relative.false_cues, 0, "{relative:?}");
    assert_eq!(relative.missed, 0, "{relative:?}");
    // Up to the first cue both runs are the same, and the ramp-relative cue needs the paper's
    // condition and more (its reference is a rise ≥ 0): it never fires first.
    for (k, (p, r)) in paper.cues.iter().zip(&relative.cues).enumerate() {
        assert!(
            r >= p,
            "run {k}: ramp-relative cue {r} before the paper's {p}"
        );
    }
}

#[test]
fn the_ramp_relative_cue_holds_under_sampled_noisy_sensing() {
    let sensed = |sc: &mut Scenario| {
        sc.controller.period = Some(1e-3);
        sc.sensing.encoder_resolution = 2.0 * std::f64::consts::PI / 65536.0;
        sc.sensing.angle_noise = 1e-5;
        sc.sensing.rate = RateSpec::Differentiated;
        sc.sensing.cutoff = 50.0;
    };
    let paper = grid(CueSpec::Paper, sensed);
    let relative = grid(CueSpec::RampRelative, sensed);
    report("paper, sensed", &paper);
    report("ramp-relative, sensed", &relative);
    assert!(paper.false_cues > 0, "{paper:?}");
    assert_eq!(relative.false_cues, 0, "{relative:?}");
    assert_eq!(relative.missed, 0, "{relative:?}");
}
