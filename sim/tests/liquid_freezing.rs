//! Water at rest rides along frozen, and goes free the moment its container moves it: a cup
//! of 40 spheres on the table freezes, weighs its water while frozen, and hands every sphere
//! back where it was as soon as it is tipped, before the tip reaches what could spill; a
//! sphere dropped onto frozen water lands on water, never more than a millimetre into a
//! sphere of it.

use clearbench_sim::objects::{Category, library};
use clearbench_sim::{ObjectPlacement, SimWorld, TIMESTEP_SECS, WorldSpec};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

const SPHERES: usize = 40;
const RADIUS_M: f64 = 0.0045;

fn water_cup() -> Result<(SimWorld, String, Vec<String>), Box<dyn std::error::Error>> {
    let Some(cup) = library()
        .into_iter()
        .find(|c| c.category == Category::WaterCup)
    else {
        return Err("no water cup in the library".into());
    };
    let spec = WorldSpec {
        objects: vec![ObjectPlacement {
            instance: cup.name.clone(),
            world_from_object: None,
        }],
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 7)?;
    for _ in 0..24 {
        world.step();
    }
    let water = world.add_liquid(&cup.name, SPHERES, RADIUS_M, 11)?;
    Ok((world, cup.name, water))
}

/// Steps `world` for `secs` of simulated time.
fn run(world: &mut SimWorld, secs: f64) {
    for _ in 0..(secs / TIMESTEP_SECS).round() as usize {
        world.step();
    }
}

fn centres(
    world: &SimWorld,
    water: &[String],
) -> Result<Vec<Point3<f64>>, Box<dyn std::error::Error>> {
    Ok(water
        .iter()
        .map(|n| {
            world
                .body_pose(n)
                .map(|p| Point3::from(p.translation.vector))
        })
        .collect::<Result<_, _>>()?)
}

#[test]
fn water_at_rest_freezes_weighs_as_much_and_a_tip_frees_it_where_it_was()
-> Result<(), Box<dyn std::error::Error>> {
    let (mut world, cup, water) = water_cup()?;
    let empty_kg = world.body_mass(&cup)?;
    assert!(!world.liquid_frozen(&cup)?, "frozen before it settled");
    let steps = |secs: f64| (secs / TIMESTEP_SECS).round() as usize;
    for _ in 0..steps(1.5) {
        world.step();
    }
    assert!(
        world.liquid_frozen(&cup)?,
        "40 spheres at rest for 1.5 s did not freeze"
    );
    // The cup carries the water's mass while it is frozen.
    let water_kg = SPHERES as f64 * 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * RADIUS_M.powi(3);
    let frozen_kg = world.body_mass(&cup)?;
    assert!(
        (frozen_kg - empty_kg - water_kg).abs() < 1e-3 * water_kg,
        "cup {empty_kg:.5} kg empty, {frozen_kg:.5} kg frozen, water {water_kg:.5} kg"
    );
    // Tip it about its rim, 10° over 1 s, as a scripted body.
    let model = world.objects()[&cup].clone();
    let start = world.body_pose(&cup)?;
    let pivot = start
        * Point3::new(
            model.inner_radius_at(model.rim_z() - 1e-3),
            0.0,
            model.rim_z(),
        );
    let axis = start.rotation * Vector3::y_axis();
    let turn_steps = steps(1.0);
    let mut released_at = None;
    let mut release_step = 0;
    for k in 1..=turn_steps {
        let before = centres(&world, &water)?;
        let cup_before = world.body_pose(&cup)?;
        let turn = UnitQuaternion::from_axis_angle(
            &axis,
            (10.0 * k as f64 / turn_steps as f64).to_radians(),
        );
        let pose =
            Translation3::from(pivot.coords) * turn * Translation3::from(-pivot.coords) * start;
        world.drive_body(&cup, &Isometry3::from(pose))?;
        world.step();
        if k == release_step + 1 && released_at.is_some() {
            // Rapier recomputes the cup's mass before the step after the release.
            let kg = world.body_mass(&cup)?;
            assert!(
                (kg - empty_kg).abs() < 1e-6,
                "the cup kept frozen mass after the release: {kg:.6} against {empty_kg:.6} kg"
            );
        }
        if released_at.is_none() && !world.liquid_frozen(&cup)? {
            // Every sphere goes free where the cup carried it: no further than the cup's own
            // wall moved in that step.
            let after = centres(&world, &water)?;
            let cup_after = world.body_pose(&cup)?;
            let wall_moved = (0..before.len())
                .map(|i| {
                    let local = cup_before.inverse_transform_point(&before[i]);
                    (cup_after * local - before[i]).norm()
                })
                .fold(0.0, f64::max);
            let jump = before
                .iter()
                .zip(&after)
                .map(|(a, b)| (b - a).norm())
                .fold(0.0, f64::max);
            assert!(
                jump <= wall_moved + 2e-4,
                "a sphere jumped {:.2} mm at release; the cup moved {:.2} mm",
                1e3 * jump,
                1e3 * wall_moved
            );
            released_at = Some(10.0 * k as f64 / turn_steps as f64);
            release_step = k;
        }
    }
    let Some(tilt_deg) = released_at else {
        panic!("tipped 10°, the water stayed frozen");
    };
    println!("released at a tilt of {tilt_deg:.2}°");
    assert!(tilt_deg <= 4.0, "released only at {tilt_deg:.2}° of tilt");
    assert!(
        !world.liquid_frozen(&cup)?,
        "the water froze again while the cup turned 10°/s"
    );
    Ok(())
}

#[test]
fn turned_off_nothing_freezes() -> Result<(), Box<dyn std::error::Error>> {
    let (mut world, cup, _) = water_cup()?;
    world.set_liquid_freezing(false);
    world.start_profiling();
    run(&mut world, 1.5);
    assert!(!world.liquid_frozen(&cup)?);
    let frozen_steps = world.profile().map(|p| p.water_frozen_steps);
    assert_eq!(frozen_steps, Some(0), "water froze with freezing off");
    world.set_liquid_freezing(true);
    run(&mut world, 1.5);
    assert!(
        world.liquid_frozen(&cup)?,
        "turned back on, the water at rest did not freeze"
    );
    world.set_liquid_freezing(false);
    assert!(
        !world.liquid_frozen(&cup)?,
        "turning it off left water frozen"
    );
    Ok(())
}

#[test]
fn a_sphere_dropped_onto_frozen_water_lands_on_it() -> Result<(), Box<dyn std::error::Error>> {
    let cups = library();
    let (Some(cup), Some(bowl)) = (
        cups.iter().find(|c| c.category == Category::WaterCup),
        cups.iter().find(|c| c.category == Category::Bowl),
    ) else {
        return Err("no water cup or bowl in the library".into());
    };
    let spec = WorldSpec {
        objects: [cup, bowl]
            .map(|o| ObjectPlacement {
                instance: o.name.clone(),
                world_from_object: None,
            })
            .to_vec(),
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 7)?;
    for _ in 0..24 {
        world.step();
    }
    let water = world.add_liquid(&cup.name, SPHERES, RADIUS_M, 11)?;
    let drop = world.add_liquid(&bowl.name, 1, RADIUS_M, 12)?;
    let steps = |secs: f64| (secs / TIMESTEP_SECS).round() as usize;
    for _ in 0..steps(1.5) {
        world.step();
    }
    assert!(
        world.liquid_frozen(&cup.name)?,
        "the cup's water did not freeze"
    );
    // The bowl's sphere, teleported 3 cm above the middle of the cup's mouth, falls in.
    let model = world.objects()[&cup.name].clone();
    let above = world.body_pose(&cup.name)? * Point3::new(0.0, 0.0, model.rim_z() + 0.03);
    world.set_body_pose(&drop[0], &Isometry3::translation(above.x, above.y, above.z))?;
    let mut deepest: f64 = 0.0;
    for _ in 0..steps(0.5) {
        world.step();
        let all = centres(&world, &water)?;
        let p = Point3::from(world.body_pose(&drop[0])?.translation.vector);
        for q in &all {
            deepest = deepest.max(2.0 * RADIUS_M - (p - q).norm());
        }
    }
    let local = world
        .body_pose(&cup.name)?
        .inverse_transform_point(&Point3::from(world.body_pose(&drop[0])?.translation.vector));
    println!(
        "the dropped sphere rests {:.1} mm above the cup's floor, at most {:.2} mm into another",
        1e3 * (local.z - model.floor_z()),
        1e3 * deepest
    );
    assert!(
        deepest < 1e-3,
        "the dropped sphere went {:.1} mm into the water",
        1e3 * deepest
    );
    assert!(
        model.cavity_contains(&local, 1e-3),
        "the dropped sphere is not in the cup: {local:?}"
    );
    Ok(())
}
