//! Benchmarks of the simulator's hot paths, on the paper's four-finger grasp (Table II placements
//! at the default object pose, both hands holding):
//!
//! - `grasp/evaluate`: one evaluation of the constrained dynamics (target ≤ 0.45 µs), and
//!   `grasp/evaluate_into` the same written into a reused `Evaluation`; `grasp/evaluate_stage`
//!   one as an integrator's inner stage makes it (what the solve reads of the touching fingers' frames,
//!   the directions rotated from the last full evaluation's, the inertia terms held for the
//!   step: five of a step's six);
//! - `grasp/vector_field`: both controllers and the dynamics, one stage of the integrator;
//! - `grasp/dopri5_step`: one Dormand–Prince step of the closed loop (six evaluations and six
//!   pairs of controller updates);
//! - `grasp/controller_update`: one hand's grasp-controller update with its own kinematics, and
//!   `grasp/controller_update_from` the law alone on the evaluation's kinematics, as the
//!   simulation calls it (target ≤ 120 ns);
//! - `parts/*`: the stages of one evaluation, to see where its time goes;
//! - `scenario/*`: whole runs without output (the paper's Fig. 1: target ≤ 2.5 ms).
//!
//! Sample sizes and times are reduced, and plots are off, so that `cargo bench -p handover` takes
//! about a minute on a two-core machine. When a scenario benchmark starts, the integration
//! counters of one run (steps, evaluations, events) are printed, so that the time per evaluation
//! can be read off.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, SamplingMode};
use handover::closed_loop::{vector_field, vector_of, ClosedLoop};
use handover::dynamics::{self, Evaluation, Frames};
use handover::integrate::dopri5_step;
use handover::model::{Hand, FINGERS, OBJECT};
use handover::sim::{NoObserver, Simulation, Vector};
use std::hint::black_box;
use std::time::{Duration, Instant};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{fig1, grasp, one_hand};

fn bench_grasp(c: &mut Criterion) {
    let g = grasp(false);
    let tau = g.torques();
    let mut group = c.benchmark_group("grasp");
    group
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(50);

    group.bench_function("evaluate", |b| {
        b.iter(|| dynamics::evaluate(black_box(&g.model), black_box(&g.state), black_box(&tau)))
    });
    // The same, written into a reused evaluation (as the simulation's vector field does).
    let mut scratch = Evaluation::zeroed();
    group.bench_function("evaluate_into", |b| {
        b.iter(|| {
            dynamics::evaluate_into(
                black_box(&g.model),
                black_box(&g.state),
                black_box(&tau),
                &mut scratch,
            )
        })
    });
    // An integrator's inner stage: the touching fingers' contact frames only, the link and
    // object directions rotated from those of the last full evaluation (here at the same
    // state), the fingers' inertia terms held for the step, as five of the six evaluations of
    // a Dormand–Prince step are made.
    let mut stage = Evaluation::zeroed();
    dynamics::evaluate_into(&g.model, &g.state, &tau, &mut stage).expect("the grasp evaluates");
    stage.hold_inertia_terms(&g.model);
    group.bench_function("evaluate_stage", |b| {
        b.iter(|| {
            dynamics::state_frames_into(
                black_box(&g.model),
                black_box(&g.state),
                Frames::Touching,
                &mut stage,
            );
            dynamics::solve_into(
                black_box(&g.model),
                black_box(&g.state),
                black_box(&tau),
                &mut stage,
            )
        })
    });

    let m = g.state.hand_measurement(Hand::Giver);
    group.bench_function("controller_update", |b| {
        b.iter(|| black_box(&g.hands[0]).update(black_box(&m)))
    });
    // The same law as the simulation calls it, on the finger kinematics and gravity terms the
    // evaluation has already computed (so only the control law itself is timed).
    let mut e = Evaluation::zeroed();
    dynamics::state_kinematics_into(&g.model, &g.state, &mut e);
    let [a, b] = Hand::Giver.fingers();
    group.bench_function("controller_update_from", |bench| {
        bench.iter(|| {
            black_box(&g.hands[0]).update_from(
                black_box(&m),
                black_box([&e.kinematics[a], &e.kinematics[b]]),
                black_box([&e.finger_dynamics[a].gravity, &e.finger_dynamics[b].gravity]),
            )
        })
    });

    // Both hands and the dynamics: one evaluation of the closed loop's vector field.
    let y0 = vector_of(&g.state, &[0.0; 3]);
    let mut workspace = ClosedLoop::zeroed();
    group.bench_function("vector_field", |b| {
        b.iter(|| {
            vector_field(
                black_box(&g.model),
                black_box(&g.hands),
                black_box(&g.state),
                0.0,
                black_box(&y0),
                &mut workspace,
            )
        })
    });

    let tol = handover::sim::Options::default().tolerance();
    let mut f =
        |t: f64, y: &Vector| vector_field(&g.model, &g.hands, &g.state, t, y, &mut workspace);
    let dy0 = f(0.0, &y0).expect("the grasp evaluates");
    group.bench_function("dopri5_step", |b| {
        b.iter(|| {
            dopri5_step(
                &mut f,
                0.0,
                black_box(&y0),
                black_box(&dy0),
                black_box(1e-3),
                &tol,
            )
        })
    });
    group.finish();
}

/// The stages of one evaluation, each for all four fingers.
fn bench_parts(c: &mut Criterion) {
    let g = grasp(false);
    let x = g.state.position;
    let v = g.state.velocity;
    let (kin, dynm, _) = dynamics::kinematics_stage(&g.model, &x, &v);
    let mut group = c.benchmark_group("parts");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30);

    group.bench_function("kinematics_stage", |b| {
        b.iter(|| dynamics::kinematics_stage(black_box(&g.model), black_box(&x), black_box(&v)))
    });
    group.bench_function("finger_kinematics_x4", |b| {
        b.iter(|| {
            let (x, v) = (black_box(&x), black_box(&v));
            std::array::from_fn::<_, FINGERS, _>(|i| {
                let q = x.fixed_rows::<3>(3 * i).into_owned();
                let qd = v.fixed_rows::<3>(3 * i).into_owned();
                g.model.fingers[i].kinematics(&q, &qd)
            })
        })
    });
    group.bench_function("finger_dynamics_x4", |b| {
        b.iter(|| {
            let (x, v) = (black_box(&x), black_box(&v));
            std::array::from_fn::<_, FINGERS, _>(|i| {
                let q = x.fixed_rows::<3>(3 * i).into_owned();
                let qd = v.fixed_rows::<3>(3 * i).into_owned();
                g.model.fingers[i].dynamics(&q, &qd, g.model.gravity)
            })
        })
    });
    group.bench_function("contact_frame_x4", |b| {
        b.iter(|| {
            let (x, v) = (black_box(&x), black_box(&v));
            let pose = x.fixed_rows::<3>(OBJECT).into_owned();
            let twist = v.fixed_rows::<3>(OBJECT).into_owned();
            std::array::from_fn::<_, FINGERS, _>(|i| {
                let qd = v.fixed_rows::<3>(3 * i).into_owned();
                dynamics::contact_frame(&g.model, i, &kin[i], &qd, &pose, &twist)
            })
        })
    });
    // The 3×3 mass-matrix inverses: closed form (what the solve uses) and by Cholesky.
    group.bench_function("mass_inverse_x4", |b| {
        b.iter(|| black_box(&dynm).map(|d| d.mass.try_inverse()))
    });
    group.bench_function("mass_cholesky_inverse_x4", |b| {
        b.iter(|| black_box(&dynm).map(|d| d.mass.cholesky().map(|c| c.inverse())))
    });
    // The trigonometry of one evaluation: three link angles per finger and the object's angle.
    group.bench_function("sin_cos_x13", |b| {
        b.iter(|| {
            let x = black_box(&x);
            let mut acc = 0.0;
            for i in 0..FINGERS {
                let a = x[3 * i];
                let bb = a + x[3 * i + 1];
                let c = bb + x[3 * i + 2];
                for v in [a, bb, c] {
                    let (s, c) = v.sin_cos();
                    acc += s + c;
                }
            }
            acc + x[OBJECT + 2].sin_cos().0
        })
    });
    group.finish();
}

/// Runs `sim` once and prints its integration counters (to read off the time per evaluation).
fn print_counters(name: &str, sim: &Simulation) {
    let mut s = sim.clone();
    let start = Instant::now();
    let report = s.run(&mut NoObserver);
    let wall = start.elapsed();
    let st = report.stats;
    eprintln!(
        "{name}: {:?}, {} steps, {} rejected, {} evaluations, {} events; this run {:.2} ms = \
         {:.0} ns per evaluation",
        report.termination,
        st.steps,
        st.rejected,
        st.evaluations,
        st.events,
        wall.as_secs_f64() * 1e3,
        wall.as_secs_f64() * 1e9 / st.evaluations as f64,
    );
}

fn bench_scenarios(c: &mut Criterion) {
    let mut group = c.benchmark_group("scenario");
    group
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6))
        .sample_size(10);
    // The Fig. 1 run by the Dormand–Prince pairs alone (`simulation.extended_stability =
    // false`), against which the default's steps by the pair of extended stability are
    // measured, and by their 5(4) pair alone (`simulation.high_order = false` too), against
    // which the 8(5,3) steps are.
    let mut dormand_prince = fig1();
    dormand_prince.options.extended_stability = false;
    let mut five = dormand_prince.clone();
    five.options.high_order = false;
    for (name, sim) in [
        ("fig1", fig1()),
        ("fig1_dormand_prince", dormand_prince),
        ("fig1_five", five),
        ("one_hand_3s", one_hand()),
    ] {
        // Printed once, and only when the benchmark is selected.
        let mut printed = false;
        group.bench_function(name, |b| {
            if !printed {
                print_counters(name, &sim);
                printed = true;
            }
            b.iter_batched(
                || sim.clone(),
                |mut s| s.run(&mut NoObserver),
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    // No plots: they cost more time than the measurements on a two-core machine.
    config = Criterion::default().without_plots();
    targets = bench_grasp, bench_parts, bench_scenarios
}
criterion_main!(benches);
