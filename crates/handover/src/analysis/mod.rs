//! Analysis of simulated states and runs: the paper's equilibrium relations (9)–(15) (one hand)
//! and (16)–(23) (two hands), the Lyapunov function (24) and its dissipation (25), the metrics
//! of a run (outcome, force angles, settle time), and the settled-state check.

pub mod check;
pub mod equilibrium;
pub mod lyapunov;
pub mod metrics;

pub use check::{equilibrium_check, settle, CheckError, CheckStage};
pub use equilibrium::{closed_loop_evaluation, one_hand_relations, two_hand_relations, Relation};
pub use lyapunov::{lyapunov, lyapunov_at};
pub use metrics::{first_event, force_angles, outcome, Outcome, RunMetrics};
