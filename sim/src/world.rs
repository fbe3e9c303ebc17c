//! The simulated scene: robot, table, floor and objects in one Rapier world.

use std::collections::BTreeMap;
use std::time::Instant;

use clearbench_robot::UrdfDocument;
use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::convert::{isometry_from_pose, pose_from_isometry, vector};
use crate::liquid::{Water, WaterContacts, water_ball};
use crate::objects::{BoxPiece, DecompositionParams, ObjectModel, find_object};
use crate::profile::PhysicsProfile;
use crate::{MotorGains, RobotSimplification, SimError, SimRobot};

/// The fixed physics timestep, s: 240 Hz, so that 2–4 mm glass walls stop 4 mm liquid
/// spheres and a grasp stays stable.
pub const TIMESTEP_SECS: f64 = 1.0 / 240.0;

/// Rapier's substeps per [`TIMESTEP_SECS`] (its `num_solver_iterations`, 4 by default). The
/// solver's cost is linear in them, and most of a pick and place's is the Fetch multibody's
/// mass matrix and its factorisation, recomputed every substep: at 2 a pick and place steps
/// about 1.6× as fast, but a held cup of water slips 8 mm (median; at most 19 mm) down the
/// fingers during the carry, against 3 mm (at most 7 mm) at 4 and at 8 substeps (30 seeded
/// pours each; the fingers then in the multibody). Below 4 the grasp is not converged, so 4
/// it stays.
pub const SOLVER_SUBSTEPS: usize = 4;

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.81;

/// How far a contact pair may drift before Rapier recomputes its contacts instead of reusing
/// them, m: under half the thinnest container wall (2.5 mm), so that nothing pushed slowly
/// against a wall crosses it on stale contacts.
pub const CONTACT_RECYCLE_DISTANCE_M: f64 = 0.001;

/// How close two colliders come before Rapier gives them speculative contacts, m (Rapier's
/// default is 2 cm). Every water sphere in a cup is within 2 cm of dozens of the cup's wall
/// boxes and of its neighbours, and each such pair was a constraint for the solver; at 5 mm
/// a pour's physics step is about four times as fast. A 4.5 mm sphere must move over 10.75 mm
/// in one 240 Hz step (2.6 m/s, a 34 cm fall) to carry its centre from outside that distance
/// past the middle of a 2.5 mm wall.
pub const PREDICTION_DISTANCE_M: f64 = 0.005;

/// The table in front of the robot: a static box standing on the floor.
#[derive(Clone, Debug, PartialEq)]
pub struct TableSpec {
    /// Extents `[x, y, z]`, m; z is the height of the top (default 0.6 × 1.2 × 0.72).
    pub size_m: [f64; 3],
    /// Centre of the table top in the robot base frame `[x, y]`, m (default 0.85, 0).
    pub centre_xy_m: [f64; 2],
    /// Coulomb friction coefficient (default 0.6).
    pub friction: f64,
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            size_m: [0.6, 1.2, 0.72],
            centre_xy_m: [0.85, 0.0],
            friction: 0.6,
        }
    }
}

impl TableSpec {
    /// Height of the table top above the floor, m.
    pub fn top_z(&self) -> f64 {
        self.size_m[2]
    }
}

/// One object to put in the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectPlacement {
    /// Instance name from the library (e.g. `water_cup_02`).
    pub instance: String,
    /// Pose of the object's canonical frame; `None` stands it upright at a random free spot on
    /// the table, drawn from the world seed.
    pub world_from_object: Option<Isometry3<f64>>,
}

/// The immutable description of a world.
#[derive(Clone, Debug)]
pub struct WorldSpec {
    /// The robot and its starting configuration, or `None` for a world without a robot.
    pub robot: Option<(UrdfDocument, DVector<f64>)>,
    /// Motor gains of the robot.
    pub gains: MotorGains,
    /// Simplifications of the simulated robot (default: none).
    pub simplification: RobotSimplification,
    /// The table, or `None`.
    pub table: Option<TableSpec>,
    /// Objects, inserted in this order.
    pub objects: Vec<ObjectPlacement>,
    /// Convex decomposition of the objects.
    pub decomposition: DecompositionParams,
    /// Friction of the objects (default 0.7).
    pub object_friction: f64,
    /// Region of the table top where random placements go, `[x_min, x_max, y_min, y_max]` in
    /// the world frame, m (default 0.68–0.85 × −0.25–0.25: within the Fetch's reach, clear of the
    /// table edge for the forearm).
    pub placement_region_m: [f64; 4],
}

impl Default for WorldSpec {
    fn default() -> Self {
        Self {
            robot: None,
            gains: MotorGains::default(),
            simplification: RobotSimplification::default(),
            table: Some(TableSpec::default()),
            objects: Vec::new(),
            decomposition: DecompositionParams::default(),
            object_friction: 0.7,
            placement_region_m: [0.68, 0.85, -0.25, 0.25],
        }
    }
}

/// A Rapier world built from a [`WorldSpec`] and a seed.
///
/// Named bodies: `floor`, `table`, every object by its instance name, liquid particles
/// `liquid_0000`…, and the robot's links (read through [`SimWorld::link_pose`]).
pub struct SimWorld {
    spec: WorldSpec,
    physics: PhysicsWorld,
    robot: Option<SimRobot>,
    bodies: BTreeMap<String, RigidBodyHandle>,
    objects: BTreeMap<String, ObjectModel>,
    gravity: Vector3<f64>,
    steps: u64,
    seed: u64,
    profile: Option<PhysicsProfile>,
    /// The water spheres, and the objects that hold them (see [`SimWorld::add_liquid`]).
    water: Water,
}

impl SimWorld {
    /// Builds the world of `spec`, drawing random placements from `seed`.
    pub fn new(spec: WorldSpec, seed: u64) -> Result<Self, SimError> {
        let mut physics = PhysicsWorld::new();
        physics.integration_parameters.dt = TIMESTEP_SECS as Real;
        physics.integration_parameters.num_solver_iterations = SOLVER_SUBSTEPS;
        // Rapier merges the per-piece manifolds of a compound into at most four points per
        // contact plane; for a cup made of hundreds of boxes it keeps speculative points and
        // drops the supporting ones, and a bowl sinks 8 mm into the table and rocks over.
        physics.integration_parameters.contact_clustering = false;
        // Rapier reuses a pair's contacts until the pair has drifted 5 cm since they were
        // computed. A finger closing slowly on a cup whose wall is 2.5 mm thick drifts less than
        // that and slides through the wall on stale contacts; recomputed every millimetre
        // (under half the thinnest wall), they hold.
        physics
            .integration_parameters
            .normalized_contact_recycle_distance = CONTACT_RECYCLE_DISTANCE_M as Real;
        physics
            .integration_parameters
            .normalized_prediction_distance = PREDICTION_DISTANCE_M as Real;
        let gravity = Vector3::new(0.0, 0.0, -GRAVITY_M_S2);
        physics.gravity = vector(&gravity);
        let mut world = Self {
            spec: spec.clone(),
            physics,
            robot: None,
            bodies: BTreeMap::new(),
            objects: BTreeMap::new(),
            gravity,
            steps: 0,
            seed,
            profile: None,
            water: Water::default(),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        // Floor: a thick static slab whose top is z = 0.
        let floor = world
            .physics
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)));
        world.insert_collider(
            ColliderBuilder::cuboid(10.0, 10.0, 0.05).friction(0.8),
            floor,
        );
        world.bodies.insert("floor".into(), floor);

        if let Some(table) = &spec.table {
            let [sx, sy, sz] = table.size_m;
            let [cx, cy] = table.centre_xy_m;
            let body =
                world
                    .physics
                    .bodies
                    .insert(RigidBodyBuilder::fixed().translation(Vector::new(
                        cx as Real,
                        cy as Real,
                        (sz / 2.0) as Real,
                    )));
            world.insert_collider(
                ColliderBuilder::cuboid((sx / 2.0) as Real, (sy / 2.0) as Real, (sz / 2.0) as Real)
                    .friction(table.friction as Real),
                body,
            );
            world.bodies.insert("table".into(), body);
        }

        if let Some((doc, q0)) = &spec.robot {
            let physics = &mut world.physics;
            world.robot = Some(SimRobot::insert(
                doc,
                Isometry3::identity(),
                q0,
                &spec.gains,
                &spec.simplification,
                &mut physics.bodies,
                &mut physics.colliders,
                &mut physics.multibody_joints,
                &mut physics.impulse_joints,
            )?);
        }

        // Objects without a pose: anywhere in the placement region, 2 cm apart.
        let table_z = spec.table.as_ref().map_or(0.0, TableSpec::top_z);
        let mut layout = crate::layout::Layout::new(table_z, 0.02, 200);
        for placement in &spec.objects {
            let object_spec =
                find_object(&placement.instance).ok_or_else(|| SimError::UnknownObject {
                    name: placement.instance.clone(),
                })?;
            if world.objects.contains_key(&object_spec.name) {
                return Err(SimError::Geometry {
                    name: object_spec.name,
                    reason: "the same instance is placed twice".into(),
                });
            }
            let model = ObjectModel::new(&object_spec);
            let pose = match placement.world_from_object {
                Some(pose) => pose,
                None => layout.place(&model, spec.placement_region_m, None, &mut rng),
            };
            world.insert_object(model, &pose)?;
        }
        Ok(world)
    }

    /// Rebuilds the world from its spec with a new seed: time, robot and objects start over.
    pub fn reset(&mut self, seed: u64) -> Result<(), SimError> {
        *self = Self::new(self.spec.clone(), seed)?;
        Ok(())
    }

    fn insert_collider(&mut self, collider: impl Into<Collider>, body: RigidBodyHandle) {
        let physics = &mut self.physics;
        physics
            .colliders
            .insert_with_parent(collider, body, &mut physics.bodies);
    }

    /// An upright pose at a free spot of the placement region, 1 mm above the table.
    fn insert_object(&mut self, model: ObjectModel, pose: &Isometry3<f64>) -> Result<(), SimError> {
        let pieces = model
            .convex_pieces(&self.spec.decomposition)
            .into_iter()
            .map(|piece| {
                let BoxPiece {
                    centre,
                    axes,
                    half_extents,
                } = piece;
                let [x, y, z] = axes.map(nalgebra::Vector3::from);
                let rotation = UnitQuaternion::from_rotation_matrix(
                    &nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(
                        &[x, y, z],
                    )),
                );
                let [hx, hy, hz] = half_extents.map(|h| h as Real);
                let object_from_piece = Isometry3::from_parts(
                    Translation3::from(nalgebra::Vector3::from(centre)),
                    rotation,
                );
                (
                    pose_from_isometry(&object_from_piece),
                    SharedShape::cuboid(hx, hy, hz),
                )
            })
            .collect::<Vec<_>>();
        let vertices: Vec<Vector> = model
            .mesh
            .vertices
            .iter()
            .map(|v| Vector::new(v[0], v[1], v[2]))
            .collect();
        let mass = MassProperties::from_trimesh(
            model.spec.material.density_kg_m3() as Real,
            &vertices,
            &model.mesh.triangles,
        );
        let body = self.physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(pose_from_isometry(pose))
                .additional_mass_properties(mass),
        );
        self.insert_collider(
            ColliderBuilder::new(SharedShape::compound(pieces))
                .density(0.0)
                .friction(self.spec.object_friction as Real),
            body,
        );
        self.bodies.insert(model.spec.name.clone(), body);
        self.objects.insert(model.spec.name.clone(), model);
        Ok(())
    }

    /// Fills `object` with `count` water spheres of `radius_m`, stacked in layers from its
    /// inside floor and jittered from `seed`. Returns their body names.
    ///
    /// While a container is steady and the water in it at rest, the spheres ride along as
    /// balls of the container's own and leave the simulation; they are handed back the
    /// moment it tilts, speeds up or turns, or more water arrives (see
    /// [`SimWorld::set_liquid_freezing`]).
    pub fn add_liquid(
        &mut self,
        object: &str,
        count: usize,
        radius_m: f64,
        seed: u64,
    ) -> Result<Vec<String>, SimError> {
        let model = self
            .objects
            .get(object)
            .cloned()
            .ok_or_else(|| SimError::UnknownObject {
                name: object.to_owned(),
            })?;
        let world_from_object = self.body_pose(object)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let spacing = 2.0 * radius_m + 0.001;
        let mut names = Vec::with_capacity(count);
        let mut spheres = Vec::with_capacity(count);
        let mut z = model.floor_z() + radius_m + 0.001;
        // Above the rim the stack continues at the rim's inner radius, dropping in.
        let rim_inner = model.inner_radius_at(model.rim_z() - 1e-4);
        while names.len() < count {
            let wall = if z < model.rim_z() {
                model
                    .inner_radius_at(z - radius_m)
                    .min(model.inner_radius_at(z + radius_m))
            } else {
                rim_inner
            };
            let max_r = wall - radius_m - 0.001;
            let n = (max_r / spacing).floor() as i64;
            for i in -n..=n {
                for j in -n..=n {
                    let (x, y) = (i as f64 * spacing, j as f64 * spacing);
                    if (x * x + y * y).sqrt() > max_r || names.len() >= count {
                        continue;
                    }
                    let jitter = Vector3::new(
                        rng.random_range(-2e-4..2e-4),
                        rng.random_range(-2e-4..2e-4),
                        0.0,
                    );
                    let p =
                        world_from_object * nalgebra::Point3::from(Vector3::new(x, y, z) + jitter);
                    let name = format!("liquid_{:04}", self.liquid_count());
                    let body = self
                        .physics
                        .bodies
                        .insert(RigidBodyBuilder::dynamic().translation(vector(&p.coords)));
                    self.insert_collider(water_ball(radius_m), body);
                    self.bodies.insert(name.clone(), body);
                    names.push(name);
                    spheres.push(body);
                }
            }
            z += spacing;
        }
        let objects = self
            .objects
            .keys()
            .filter_map(|name| Some((name.clone(), *self.bodies.get(name)?)))
            .collect::<Vec<_>>();
        self.water.add(&spheres, radius_m, objects);
        Ok(names)
    }

    /// Whether water at rest in a steady container rides along frozen (on by default). Off,
    /// every sphere is simulated at every step; turning it off releases the water frozen
    /// now.
    pub fn set_liquid_freezing(&mut self, on: bool) {
        self.water.set_enabled(on, &mut self.physics);
    }

    /// Whether some water is frozen in `container` now.
    pub fn liquid_frozen(&self, container: &str) -> Result<bool, SimError> {
        Ok(self.water.is_frozen(Some(self.handle(container)?)))
    }

    fn liquid_count(&self) -> usize {
        self.bodies
            .keys()
            .filter(|k| k.starts_with("liquid_"))
            .count()
    }

    /// Advances the simulation by one [`TIMESTEP_SECS`]: motors first, then physics.
    pub fn step(&mut self) {
        let motors_started = self.profile.is_some().then(Instant::now);
        // Joint motors track the command, compensating gravity at the current state.
        if let Some(robot) = &mut self.robot {
            robot.update_motors(
                &self.gravity,
                &self.physics.bodies,
                &mut self.physics.multibody_joints,
                &mut self.physics.impulse_joints,
            );
        }
        let motors_ms = motors_started.map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e3);
        // Contacts, constraints and integration.
        self.physics.step_with_events(&WaterContacts, &());
        self.water
            .update(&mut self.physics, &self.objects, &self.gravity);
        self.steps += 1;
        if let Some(profile) = &mut self.profile {
            profile.add_step(&self.physics.physics_pipeline.counters, motors_ms);
            profile.add_water(!self.water.is_empty(), self.water.is_frozen(None));
        }
    }

    /// Starts summing Rapier's per-stage counters over the following steps (see
    /// [`SimWorld::profile`]); a profile already running starts over.
    pub fn start_profiling(&mut self) {
        self.physics.physics_pipeline.counters.enable();
        self.profile = Some(PhysicsProfile::default());
    }

    /// The steps' time by stage since [`SimWorld::start_profiling`], or `None` when not
    /// profiling.
    pub fn profile(&self) -> Option<&PhysicsProfile> {
        self.profile.as_ref()
    }

    /// Simulated time since construction or reset, s.
    pub fn time_secs(&self) -> f64 {
        self.steps as f64 * TIMESTEP_SECS
    }

    /// Steps taken since construction or reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The seed this world was built from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The spec this world was built from.
    pub fn spec(&self) -> &WorldSpec {
        &self.spec
    }

    /// Names of all bodies, sorted.
    pub fn body_names(&self) -> impl Iterator<Item = &str> {
        self.bodies.keys().map(String::as_str)
    }

    /// The objects of the scene by instance name.
    pub fn objects(&self) -> &BTreeMap<String, ObjectModel> {
        &self.objects
    }

    fn handle(&self, name: &str) -> Result<RigidBodyHandle, SimError> {
        self.bodies
            .get(name)
            .copied()
            .ok_or_else(|| SimError::UnknownBody {
                name: name.to_owned(),
                valid: self.bodies.keys().cloned().collect(),
            })
    }

    /// Pose of a named body (object, table, floor, liquid particle) in the world.
    pub fn body_pose(&self, name: &str) -> Result<Isometry3<f64>, SimError> {
        let handle = self.handle(name)?;
        let frozen = || self.water.frozen_pose(handle, &self.physics);
        Ok(match self.physics.bodies.get(handle) {
            Some(b) if b.is_enabled() => isometry_from_pose(b.position()),
            Some(b) => frozen().unwrap_or_else(|| isometry_from_pose(b.position())),
            None => Isometry3::identity(),
        })
    }

    /// Mass of a named body, kg: its own with everything it carries (a container's frozen
    /// water included).
    pub fn body_mass(&self, name: &str) -> Result<f64, SimError> {
        let handle = self.handle(name)?;
        Ok(self
            .physics
            .bodies
            .get(handle)
            .map_or(0.0, |b| b.mass() as f64))
    }

    /// Teleports a named body to `pose`, at rest.
    pub fn set_body_pose(&mut self, name: &str, pose: &Isometry3<f64>) -> Result<(), SimError> {
        let handle = self.handle(name)?;
        // Frozen water goes free first: a teleported container leaves it where it was, and a
        // frozen sphere teleported is a free one.
        self.water.release_around(handle, &mut self.physics);
        if let Some(body) = self.physics.bodies.get_mut(handle) {
            body.set_position(pose_from_isometry(pose), true);
            body.set_linvel(Vector::ZERO, true);
            body.set_angvel(Vector::ZERO, true);
        }
        Ok(())
    }

    /// Drives a named body to `pose` over the next step, as a scripted (kinematic) body: it
    /// gets there whatever touches it, and what it meets is pushed with the motion's
    /// velocity and woken. The body stays scripted from then on.
    pub fn drive_body(&mut self, name: &str, pose: &Isometry3<f64>) -> Result<(), SimError> {
        let handle = self.handle(name)?;
        if let Some(body) = self.physics.bodies.get_mut(handle) {
            if !body.is_kinematic() {
                body.set_body_type(RigidBodyType::KinematicPositionBased, true);
            }
            body.set_next_kinematic_position(pose_from_isometry(pose));
        }
        Ok(())
    }

    /// The robot, if the world has one.
    pub fn robot(&self) -> Option<&SimRobot> {
        self.robot.as_ref()
    }

    fn no_robot(&self) -> SimError {
        SimError::UnknownBody {
            name: "robot".into(),
            valid: self.bodies.keys().cloned().collect(),
        }
    }

    fn robot_or_err(&self) -> Result<&SimRobot, SimError> {
        self.robot.as_ref().ok_or_else(|| self.no_robot())
    }

    /// The robot with the physics state it lives in, both mutable.
    fn robot_and_physics(&mut self) -> Result<(&mut SimRobot, &mut PhysicsWorld), SimError> {
        if self.robot.is_none() {
            return Err(self.no_robot());
        }
        match &mut self.robot {
            Some(robot) => Ok((robot, &mut self.physics)),
            None => unreachable!("checked just above"),
        }
    }

    /// Measured joint positions of the robot, configuration order, rad or m.
    pub fn joint_positions(&self) -> Result<DVector<f64>, SimError> {
        Ok(self.robot_or_err()?.joint_positions(
            &self.physics.bodies,
            &self.physics.multibody_joints,
            &self.physics.impulse_joints,
        ))
    }

    /// Measured joint velocities of the robot, rad/s or m/s.
    pub fn joint_velocities(&self) -> Result<DVector<f64>, SimError> {
        Ok(self.robot_or_err()?.joint_velocities(
            &self.physics.bodies,
            &self.physics.multibody_joints,
            &self.physics.impulse_joints,
        ))
    }

    /// Teleports the robot to `q`, at rest, and commands it to hold there.
    pub fn set_joint_positions(&mut self, q: &DVector<f64>) -> Result<(), SimError> {
        let (robot, physics) = self.robot_and_physics()?;
        robot.set_joint_positions(
            q,
            &mut physics.bodies,
            &mut physics.multibody_joints,
            &physics.impulse_joints,
        )
    }

    /// Commands the robot's joint motors to `q` (clamped to the limits).
    pub fn set_joint_command(&mut self, q: &DVector<f64>) -> Result<(), SimError> {
        self.robot_and_physics()?.0.set_command(q)
    }

    /// Limits a robot joint's effort (see [`SimRobot::set_effort_limit`]).
    pub fn set_effort_limit(&mut self, joint: &str, max_effort: f64) -> Result<(), SimError> {
        self.robot_and_physics()?
            .0
            .set_effort_limit(joint, max_effort)
    }

    /// Colliders of a robot link.
    pub fn link_collider_count(&self, link: &str) -> Result<usize, SimError> {
        self.robot_or_err()?
            .collider_count(link, &self.physics.bodies)
    }

    /// Pose of a robot link (any URDF link, frames included) in the world.
    pub fn link_pose(&mut self, link: &str) -> Result<Isometry3<f64>, SimError> {
        let (robot, physics) = self.robot_and_physics()?;
        robot.world_from_link(
            link,
            &physics.bodies,
            &physics.multibody_joints,
            &physics.impulse_joints,
        )
    }

    /// The full dynamic state (pose and velocity of every body, in insertion order) as bytes,
    /// for bit-exact determinism checks.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        for (_, body) in self.physics.bodies.iter() {
            let p = body.position();
            let (v, w) = (body.linvel(), body.angvel());
            let values = [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
                v.x,
                v.y,
                v.z,
                w.x,
                w.y,
                w.z,
            ];
            values
                .iter()
                .for_each(|x| bytes.extend_from_slice(&x.to_le_bytes()));
        }
        bytes
    }
}
