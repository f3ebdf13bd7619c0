//! Tests of `placement` and of the scenario's explicit joint angles: inverse kinematics round
//! trips, the Table II placement, unreachable placements, and explicit angles checked against
//! the faces.

use handover::dynamics;
use handover::model::{face_of, Elbow, Face, Finger, Model, FINGERS};
use handover::placement::*;
use handover::sim::Termination;
use nalgebra::{Vector2, Vector3, Vector6};
use proptest::prelude::*;
use std::f64::consts::PI;

mod common;
use common::reference::*;

// ---------------------------------------------------------------------------------------------
// 7. Inverse kinematics and the Table II placement
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(small_config(512))]

    /// A placement built from a random configuration (the object put where that fingertip
    /// touches its face) is reachable; placing it and reading it back gives zero gap and the
    /// same contact height, orientation and elbow, and the original joint angles.
    #[test]
    fn placing_a_finger_and_reading_it_back_round_trips(
        i in 0..FINGERS,
        q1 in -PI..PI,
        q2_magnitude in 0.05..3.0f64,
        positive_elbow in any::<bool>(),
        q3 in -PI..PI,
        theta in -PI..PI,
        height in -0.018..0.018f64,
    ) {
        let model = Model::paper();
        let q = Vector3::new(q1, if positive_elbow { q2_magnitude } else { -q2_magnitude }, q3);
        let tip = model.fingers[i].tip_position(&q);
        let side = match face_of(i) {
            Face::Left => -1.0,
            Face::Right => 1.0,
        };
        let offset = side * (0.5 * model.object.width + model.fingers[i].tip_radius);
        let p_o = tip - rot(theta, Vector2::new(offset, height));
        let pose = Vector3::new(p_o.x, p_o.y, theta);
        let placement = Placement {
            edge: None,
            contact_height: height,
            orientation: Finger::orientation(&q),
            elbow: if positive_elbow { Elbow::Positive } else { Elbow::Negative },
        };
        let placed = place_finger(&model, i, &pose, &placement).unwrap();
        for k in 0..3 {
            prop_assert!(angle_diff(placed[k], q[k]).abs() <= 1e-9, "q {placed} vs {q}");
        }
        let (read, gap) = read_placement(&model, i, &placed, &pose);
        prop_assert!(gap.abs() <= 1e-12, "gap {gap:e}");
        prop_assert!((read.contact_height - height).abs() <= 1e-12);
        prop_assert!(angle_diff(read.orientation, placement.orientation).abs() <= 1e-12);
        prop_assert_eq!(read.elbow, placement.elbow);
        // The contact frame agrees: zero gap, contact point at the requested height.
        let x = stack(&placed, &pose);
        let c = frame(&model, i, &x, &Vector6::zeros());
        prop_assert!(c.gap.abs() <= 1e-12);
        prop_assert!((c.point_in_object.y - height).abs() <= 1e-12);
        prop_assert!((c.point_in_object.x - model.object.width * side * 0.5).abs() <= 1e-12);
    }
}

#[test]
fn table_ii_placements_reproduce_the_table_ii_joint_angles() {
    let model = Model::paper();
    let pose = pose_vector(DEFAULT_OBJECT_POSE);
    let mut worst: f64 = 0.0;
    for i in 0..FINGERS {
        let q = place_finger(&model, i, &pose, &TABLE_II_PLACEMENTS[i]).unwrap();
        for k in 0..3 {
            let d = angle_diff(q[k], TABLE_II_JOINTS_DEG[i][k].to_radians()).to_degrees();
            worst = worst.max(d.abs());
        }
    }
    eprintln!("Table II joint angles reproduced within {worst:e} degrees");
    assert!(worst <= 3e-4, "{worst} degrees");
}

#[test]
fn table_ii_printed_object_pose_leaves_the_tips_about_29_micrometres_off_the_faces() {
    let model = Model::paper();
    let q = table_ii_joints();
    let printed = pose_vector(TABLE_II_OBJECT);
    let corrected = pose_vector(DEFAULT_OBJECT_POSE);
    let mut printed_gaps = [0.0; FINGERS];
    let mut corrected_gaps = [0.0; FINGERS];
    for i in 0..FINGERS {
        let (_, gap) = read_placement(&model, i, &q[i], &printed);
        // The same gap from the contact frame.
        let c = frame(&model, i, &stack(&q[i], &printed), &Vector6::zeros());
        assert!((c.gap - gap).abs() <= 1e-15);
        printed_gaps[i] = gap;
        corrected_gaps[i] = read_placement(&model, i, &q[i], &corrected).1;
    }
    eprintln!(
        "gaps at the printed pose {printed_gaps:?} m, at the corrected pose {corrected_gaps:?} m"
    );
    for i in 0..FINGERS {
        assert!(
            (25e-6..=35e-6).contains(&printed_gaps[i].abs()),
            "finger {}: gap {:e} m",
            i + 1,
            printed_gaps[i]
        );
        assert!(
            corrected_gaps[i].abs() <= 0.2e-6,
            "finger {}: {:e} m",
            i + 1,
            corrected_gaps[i]
        );
    }
    // θ_o is in radians: read as degrees the tips would be millimetres off their faces.
    let degrees = Vector3::new(printed.x, printed.y, printed.z.to_radians());
    let worst = (0..FINGERS)
        .map(|i| read_placement(&model, i, &q[i], &degrees).1.abs())
        .fold(0.0, f64::max);
    let printed_worst = printed_gaps.iter().fold(0.0f64, |a, g| a.max(g.abs()));
    assert!(worst > 10.0 * printed_worst, "{worst} m");
}

#[test]
fn unreachable_placements_are_errors_not_panics() {
    let model = Model::paper();
    let pose = pose_vector(DEFAULT_OBJECT_POSE);
    // Far beyond the finger's reach.
    for i in 0..FINGERS {
        let p = Placement {
            contact_height: if i < 2 { 0.5 } else { -0.5 },
            ..TABLE_II_PLACEMENTS[i]
        };
        let err = place_finger(&model, i, &pose, &p).unwrap_err();
        assert_eq!(err.finger, i + 1);
        assert!(err.source.distance > err.source.max);
    }
    // Wrist on the base: closer than |L_1 − L_2|.
    let finger = &model.fingers[0];
    let phi = 0.3;
    let tip = finger.base + dir(phi) * finger.links[2].length;
    let err = finger
        .inverse_kinematics(tip, phi, Elbow::Positive)
        .unwrap_err();
    assert!(err.distance < err.min);
    // Nonsense input.
    assert!(finger
        .inverse_kinematics(Vector2::new(f64::NAN, 0.0), 0.0, Elbow::Negative)
        .is_err());
    // placed_state forwards the error.
    let mut bad = TABLE_II_PLACEMENTS.map(Some);
    bad[3] = Some(Placement {
        contact_height: -1.0,
        ..TABLE_II_PLACEMENTS[3]
    });
    let err = placed_state(&model, &pose, &bad, &parked()).unwrap_err();
    assert_eq!(err.finger, 4);
}

#[test]
fn explicit_table_ii_joint_angles_are_accepted_on_the_consistent_pose_and_refused_on_the_printed_one(
) {
    use handover::scenario::Scenario;
    let q = table_ii_joints();
    let angles = [0, 1].map(|k| [q[k][0], q[k][1], q[k][2]]);
    let mut sc = Scenario::default();
    sc.giver.joint_angles = Some(angles);
    let sim = sc
        .build()
        .expect("Table II's angles fit the consistent pose");
    let (_, _, contacts) = dynamics::kinematics_stage(
        &sim.model,
        &sim.data.state.position,
        &sim.data.state.velocity,
    );
    for k in 0..2 {
        // Projected onto the faces by at most the 0.17 µm they were off.
        assert!(contacts[k].gap.abs() < 1e-14, "gap {}", contacts[k].gap);
        let moved = (sim.data.state.joint_angles(k) - q[k]).amax();
        assert!(moved < 1e-5, "finger {} moved {moved} rad", k + 1);
    }
    sc.object.pose = TABLE_II_OBJECT;
    let err = sc.build().expect_err("29 µm off at the printed pose");
    assert_eq!(err[0].key, "giver.joint_angles[0]");
    assert!(err[0].expected.contains("2.9"), "{}", err[0].expected);
}

#[test]
fn explicit_receiver_joint_angles_are_checked_against_the_object_where_it_is_at_t0() {
    use handover::scenario::Scenario;
    use handover::sim::{NoObserver, SimError};
    // Table II's receiver angles fit the object's initial pose, but the giver alone lets the
    // object sag about a millimetre before t_0: the placement is refused then, with the reason.
    let q = table_ii_joints();
    let mut sc = Scenario::default();
    sc.receiver.joint_angles = Some([2, 3].map(|i| [q[i][0], q[i][1], q[i][2]]));
    let mut sim = sc.build().expect("valid scenario");
    sim.options.record_interval = None;
    let report = sim.run(&mut NoObserver);
    match report.termination {
        Termination::Failed(
            ref e @ SimError::Placement {
                time,
                finger,
                explicit,
                ..
            },
        ) => {
            assert_eq!(time, sc.timeline.receiver_contact);
            assert_eq!((finger, explicit), (2, true));
            let message = sc.explain(e);
            assert!(message.contains("receiver.joint_angles[0]"), "{message}");
        }
        other => panic!("expected a placement failure, got {other:?}"),
    }
}
