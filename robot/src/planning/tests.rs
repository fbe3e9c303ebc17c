use super::*;

/// The default side grasp of `target` with nothing in the way and everything reachable.
fn grasp_of(target: &ObjectEstimate) -> Result<GraspPlan, RobotError> {
    plan_side_grasp(
        target,
        &[],
        &Point3::origin(),
        &GraspParams::default(),
        &mut |_| true,
    )
}

fn cup(name: &str, x: f64, y: f64, width: f64) -> ObjectEstimate {
    ObjectEstimate {
        name: name.into(),
        world_from_object: Isometry3::translation(x, y, 0.78),
        size_m: [width, width, 0.12],
    }
}

#[test]
fn side_grasp_is_orthogonal_to_the_axis_and_centred() -> Result<(), RobotError> {
    let target = cup("water_cup_09", 0.7, 0.1, 0.07);
    let plan = plan_side_grasp(
        &target,
        &[],
        &Point3::origin(),
        &GraspParams::default(),
        &mut |_| true,
    )?;
    assert!(plan.approach.dot(&Vector3::z()).abs() < 1e-12);
    assert!(
        (plan.grasp.translation.vector - target.world_from_object.translation.vector).norm()
            < 1e-12
    );
    // Approaching from the robot: along the base-to-object direction.
    let facing = Vector3::new(0.7, 0.1, 0.0).normalize();
    assert!(plan.approach.dot(&facing) > 0.99);
    // Fingers close horizontally.
    assert!((plan.grasp.rotation * Vector3::y()).z.abs() < 1e-12);
    Ok(())
}

#[test]
fn short_objects_are_grasped_above_their_centre() -> Result<(), RobotError> {
    let mut low = cup("water_cup_09", 0.7, 0.0, 0.07);
    low.world_from_object = Isometry3::translation(0.7, 0.0, 0.72 + 0.042);
    low.size_m[2] = 0.084;
    let params = GraspParams {
        support_z_m: Some(0.72),
        ..GraspParams::default()
    };
    let plan = plan_side_grasp(&low, &[], &Point3::origin(), &params, &mut |_| true)?;
    assert!((plan.grasp.translation.z - (0.72 + 0.055)).abs() < 1e-12);
    let tall = cup("water_cup_10", 0.7, 0.0, 0.07);
    let plan = plan_side_grasp(&tall, &[], &Point3::origin(), &params, &mut |_| true)?;
    assert!(
        (plan.grasp.translation.z - 0.78).abs() < 1e-12,
        "tall cups at the centre"
    );
    Ok(())
}

#[test]
fn the_fingers_move_the_held_object_and_catch_a_bad_grasp() -> Result<(), RobotError> {
    let target = cup("water_cup_09", 0.7, 0.0, 0.07);
    let plan = grasp_of(&target)?;
    // Closed on a 6.6 cm wide cup held 4 mm towards the right finger.
    let reading = FingerReading {
        right_m: 0.037 - 0.001,
        left_m: 0.029 - 0.001,
    };
    let checked = check_grasp(&plan, &target, reading, 0.001)?;
    assert!((checked.width_m - 0.066).abs() < 1e-12);
    assert!((checked.offset_m - 0.004).abs() < 1e-12);
    let held = plan.grasp * checked.grasp.gripper_from_object;
    let planned = plan.grasp * plan.gripper_from_object;
    let moved = held.translation.vector - planned.translation.vector;
    assert!((moved - plan.grasp.rotation * Vector3::new(0.0, 0.004, 0.0)).norm() < 1e-12);
    // The place puts the gripper where that object ends up on the target.
    let on = Point3::new(0.5, 0.3, 0.72);
    let place = plan_place(&checked.grasp, target.size_m, &on, 0.0, 0.1);
    let placed = place.place * checked.grasp.gripper_from_object;
    assert!((placed.translation.vector.xy() - on.coords.xy()).norm() < 1e-12);
    // One finger inside the wall, or nothing between them.
    for (right_m, left_m) in [(0.03, 0.005), (0.0, 0.0), (f64::NAN, 0.03)] {
        let bad = check_grasp(&plan, &target, FingerReading { right_m, left_m }, 0.001);
        assert!(
            matches!(bad, Err(RobotError::GraspCheck { .. })),
            "{right_m} {left_m}"
        );
    }
    Ok(())
}

#[test]
fn wide_objects_are_rejected_and_blocked_approaches_avoided() -> Result<(), RobotError> {
    let bowl = cup("bowl_09", 0.7, 0.0, 0.16);
    let err = plan_side_grasp(
        &bowl,
        &[],
        &Point3::origin(),
        &GraspParams::default(),
        &mut |_| true,
    );
    assert!(matches!(err, Err(RobotError::TooWide { .. })));
    // An obstacle right in front of the cup forces another approach direction.
    let target = cup("water_cup_09", 0.7, 0.0, 0.07);
    let blocker = cup("wine_cup_10", 0.62, 0.0, 0.07);
    let plan = plan_side_grasp(
        &target,
        &[blocker],
        &Point3::origin(),
        &GraspParams::default(),
        &mut |_| true,
    )?;
    assert!(plan.approach.dot(&Vector3::x()) < 0.99);
    Ok(())
}

#[test]
fn place_puts_the_bottom_two_centimetres_above_the_target() -> Result<(), RobotError> {
    let target = cup("water_cup_09", 0.7, 0.1, 0.07);
    let grasp = plan_side_grasp(
        &target,
        &[],
        &Point3::origin(),
        &GraspParams::default(),
        &mut |_| true,
    )?;
    let spot = Point3::new(0.75, -0.2, 0.72);
    let place = plan_place(&grasp, target.size_m, &spot, 0.02, 0.1);
    let object = place.place * grasp.gripper_from_object;
    let bottom = object.translation.z - 0.06;
    assert!((bottom - (0.72 + 0.02)).abs() < 1e-12);
    assert!((object.rotation * Vector3::z() - Vector3::z()).norm() < 1e-12);
    assert!(
        (object.translation.x - 0.75).abs() < 1e-12 && (object.translation.y + 0.2).abs() < 1e-12
    );
    Ok(())
}

#[test]
fn pour_keeps_the_cup_upright_then_tilts_it_about_its_lip() -> Result<(), RobotError> {
    let target = cup("water_cup_09", 0.7, 0.2, 0.07);
    let grasp = grasp_of(&target)?;
    let bowl = ObjectEstimate {
        name: "bowl_09".into(),
        world_from_object: Isometry3::translation(0.75, -0.1, 0.75),
        size_m: [0.15, 0.15, 0.06],
    };
    let tilt = 135f64.to_radians();
    let from = target.centre();
    let pour = plan_pour(&grasp, target.size_m, &from, &bowl, 0.03, tilt);
    let upright = pour.above * grasp.gripper_from_object;
    assert!((upright.rotation * Vector3::z() - Vector3::z()).norm() < 1e-12);
    // The cup's bottom clears the bowl's rim (0.78) by 3 cm.
    assert!((upright.translation.z - 0.06 - (0.78 + 0.03)).abs() < 1e-12);
    let tilted = pour.tilted * grasp.gripper_from_object;
    let angle = (tilted.rotation * Vector3::z()).angle(&Vector3::z());
    assert!((angle - tilt).abs() < 1e-9);
    assert!(pour.tilt_axis.z.abs() < 1e-12);
    // The mouth turns towards the bowl, away from where the cup came from.
    let mouth = tilted.rotation * Vector3::z();
    assert!(mouth.y < 0.0, "{mouth:?}");
    // The cup rolls about the approach: the lip faces across it, on the bowl's side.
    let towards = Vector3::z().cross(&grasp.approach).normalize() * -1.0;
    assert!(towards.dot(&Vector3::new(0.05, -0.3, 0.0)) > 0.0);
    assert!(pour.tilt_axis.cross(&grasp.approach).norm() < 1e-9);
    // The lip (the rim point facing the bowl) keeps its place over the bowl, short of the
    // centre by half the bowl's radius, and sinks to 3 cm above the rim.
    let lip_in_object = upright.rotation.inverse() * (towards * 0.035) + Vector3::z() * 0.06;
    let expected_xy = Vector3::new(0.75, -0.1, 0.0) - towards * (0.5 * 0.075);
    for k in 0..=9 {
        let theta = tilt * k as f64 / 9.0;
        let object = pour.gripper_at(theta) * grasp.gripper_from_object;
        let lip = object * Point3::from(lip_in_object);
        assert!((lip.x - expected_xy.x).abs() < 1e-9, "{theta}: {lip:?}");
        assert!((lip.y - expected_xy.y).abs() < 1e-9, "{theta}: {lip:?}");
        let expected_z = 0.78 + 0.03 + 0.12 * theta.cos().max(0.0);
        assert!((lip.z - expected_z).abs() < 1e-9, "{theta}: {lip:?}");
    }
    Ok(())
}

#[test]
fn the_hand_never_swings_under_the_cup_while_it_pours() -> Result<(), RobotError> {
    // Bowls beside, in front of and between the cup and the robot (the last is where a tilt
    // towards the bowl used to swing the hand down into it).
    let bowls = [(0.75, -0.1), (1.0, 0.25), (0.65, 0.0), (0.7, -0.15)];
    for (cx, cy) in [(0.7, 0.2), (0.9, 0.1), (0.95, -0.05)] {
        let target = cup("water_cup_09", cx, cy, 0.07);
        let grasp = grasp_of(&target)?;
        for (bx, by) in bowls {
            let bowl = ObjectEstimate {
                name: "bowl_09".into(),
                world_from_object: Isometry3::translation(bx, by, 0.75),
                size_m: [0.15, 0.15, 0.06],
            };
            let tilt = 135f64.to_radians();
            let pour = plan_pour(&grasp, target.size_m, &target.centre(), &bowl, 0.03, tilt);
            for k in 0..=27 {
                let theta = tilt * k as f64 / 27.0;
                let gripper = pour.gripper_at(theta);
                let object = gripper * grasp.gripper_from_object;
                // The cup's lowest point: a rim or bottom point of its 7 × 12 cm cylinder.
                let lowest = (0..72)
                    .flat_map(|j| {
                        let a = std::f64::consts::TAU * j as f64 / 72.0;
                        [0.06, -0.06]
                            .map(|z| (object * Point3::new(0.035 * a.cos(), 0.035 * a.sin(), z)).z)
                    })
                    .fold(f64::INFINITY, f64::min);
                // The palm and the wrist, up to 15 cm behind the grasp point.
                for back in [0.0, 0.05, 0.10, 0.15] {
                    let hand = gripper * Point3::new(-back, 0.0, 0.0);
                    assert!(
                        hand.z >= lowest + 0.03,
                        "cup ({cx}, {cy}), bowl ({bx}, {by}), {:.0}°: the hand {back} m back is at {:.3}, the cup's lowest point at {lowest:.3}",
                        theta.to_degrees(),
                        hand.z
                    );
                }
            }
        }
    }
    Ok(())
}
