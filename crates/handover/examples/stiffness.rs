//! What limits the integrator's step along a run: the eigenvalues of the closed loop's Jacobian
//! ∂ẏ/∂y (over the coordinates and velocities, by central differences of the vector field) at
//! instants of the paper's Fig. 1 run, or of a preset's.
//!
//! ```sh
//! cargo run --release -p handover --example stiffness [PRESET]
//! ```
//!
//! For each instant it prints the contact modes (`R` rolling, `S` sliding, `-` separated, `L`
//! locked) and, for the held part (the object and the hands holding it), the fastest real
//! eigenvalue, the fastest oscillatory pair and the step at which the fastest real mode reaches
//! the Dormand–Prince method's stability limit on the negative real axis (h |λ| ≈ 3.31): where a
//! phase's steps sit at that bound, the step is set by stability, not by accuracy (`fig1_steps`
//! prints the steps per phase). The free hands' fingers (an opened giver's, which coast apart)
//! get their fastest real eigenvalue of their own. Once nothing touches the object (it has
//! dropped), the held part is shown as `–`.

use handover::closed_loop::{vector_field, vector_of, ClosedLoop};
use handover::model::{hand_of, DOF, FINGERS};
use handover::scenario::load::{load, Origin, Source};
use handover::scenario::presets;
use handover::sim::{NoObserver, Termination};
use handover::state::ContactMode;
use nalgebra::{Complex, DMatrix};

/// The Dormand–Prince 5(4) method's stability limit on the negative real axis, h |λ| [-].
const REAL_AXIS_LIMIT: f64 = 3.31;

/// Instants at which the Jacobian is taken [s].
const INSTANTS: [f64; 8] = [1.0, 3.0, 5.0, 6.0, 6.8, 7.2, 9.0, 11.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let preset = std::env::args().nth(1).unwrap_or_else(|| "fig1".into());
    let text = presets::find(&preset)
        .ok_or_else(|| format!("no preset {preset:?} (see `handover presets`)"))?
        .text;
    // As the command line loads a preset: a recorded receiver gets its embedded recording.
    let source = Source {
        origin: Origin::Preset(preset.clone()),
        text: text.into(),
    };
    let mut loaded = load(source, &[])?;
    loaded.resolve_recording(|path| Err(format!("{} is not embedded", path.display())))?;
    let end = loaded.scenario.timeline.end;
    let mut sim = loaded.build()?;
    sim.options.record_interval = None;
    println!("{preset}: the closed loop's fastest modes");
    println!("        fingers  held part (object, holding hands)        free hands");
    println!("t [s]   1234     real λ [1/s]  pair [1/s]  step [ms]   real λ [1/s]");
    // One run, resumed from instant to instant.
    for t in INSTANTS.into_iter().filter(|&t| t < end) {
        sim.options.end_time = t;
        let report = sim.run(&mut NoObserver);
        let dropped = match report.termination {
            Termination::Failed(e) => {
                return Err(format!("the run to t = {t} s failed: {e}").into())
            }
            Termination::Dropped => true,
            Termination::EndTime => false,
        };
        let d = &sim.data;
        let y = vector_of(&d.state, &d.quadrature);
        let n = 2 * DOF;
        let mut workspace = ClosedLoop::zeroed();
        let mut field = |y| {
            vector_field(
                &sim.model,
                &d.hands,
                &d.state,
                d.state.time,
                &y,
                &mut workspace,
            )
        };
        let mut jacobian = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            let e = 1e-7 * y[j].abs().max(1e-2);
            let (mut plus, mut minus) = (y, y);
            plus[j] += e;
            minus[j] -= e;
            let (fp, fm) = (field(plus)?, field(minus)?);
            for i in 0..n {
                jacobian[(i, j)] = (fp[i] - fm[i]) / (2.0 * e);
            }
        }
        // A hand none of whose fingers touches the object neither acts on it nor reads it (its
        // controller reads its own joints only), so the Jacobian is block-diagonal between the
        // held part (the object and the hands holding it, a separated finger of such a hand
        // included: its controller couples it to its partner) and the free hands' fingers, and
        // each part has its own eigenvalues (locked fingers none).
        let state = &d.state;
        let holds = |i: usize| {
            hand_of(i)
                .fingers()
                .iter()
                .any(|&k| state.modes[k].touching())
        };
        let part = |held: bool| -> Vec<usize> {
            let mut bodies: Vec<usize> = (0..FINGERS)
                .filter(|&i| !state.locked[i] && holds(i) == held)
                .collect();
            if held && !bodies.is_empty() {
                bodies.push(FINGERS);
            }
            let coordinates: Vec<usize> = bodies.iter().flat_map(|b| 3 * b..3 * b + 3).collect();
            let velocities = coordinates.iter().map(|k| k + DOF);
            coordinates.iter().copied().chain(velocities).collect()
        };
        let fastest = |indices: &[usize]| -> (Option<Complex<f64>>, Option<Complex<f64>>) {
            if indices.is_empty() {
                return (None, None);
            }
            let block = jacobian.select_rows(indices).select_columns(indices);
            let eigenvalues: Vec<Complex<f64>> =
                block.complex_eigenvalues().iter().copied().collect();
            let largest = |oscillatory: bool| {
                eigenvalues
                    .iter()
                    .filter(|z| z.norm() > 1e-6 && (z.im.abs() > 1e-6 * z.norm()) == oscillatory)
                    .max_by(|a, b| a.norm().total_cmp(&b.norm()))
                    .copied()
            };
            (largest(false), largest(true))
        };
        let modes: String = state
            .modes
            .iter()
            .zip(state.locked)
            .map(|(m, locked)| match m {
                _ if locked => 'L',
                ContactMode::Rolling => 'R',
                ContactMode::Sliding(_) => 'S',
                ContactMode::Separated => '-',
            })
            .collect();
        let real = |z: Option<Complex<f64>>| z.map_or("–".into(), |z| format!("{:.0}", z.re));
        let pair = |z: Option<Complex<f64>>| {
            z.map_or("–".into(), |z| {
                format!("{:.0} ± {:.0}i", z.re, z.im.abs())
            })
        };
        let (held_real, held_pair) = fastest(&part(true));
        let (free_real, _) = fastest(&part(false));
        let bound = held_real.map_or("–".into(), |z| {
            format!("{:.1}", 1e3 * REAL_AXIS_LIMIT / z.re.abs())
        });
        println!(
            "{:5.2}   {modes:<8} {:>12}  {:<11} {:>9} {:>14}",
            state.time,
            real(held_real),
            pair(held_pair),
            bound,
            real(free_real),
        );
        if dropped {
            println!(
                "the object dropped: the run ends at t = {:.3} s",
                state.time
            );
            break;
        }
    }
    Ok(())
}
