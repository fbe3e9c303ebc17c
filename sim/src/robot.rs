//! A URDF robot as a fixed-base Rapier multibody with position motors; joints named in
//! [`RobotSimplification::impulse_joints`] hang from it on Rapier impulse joints instead.

use std::path::Path;

use clearbench_robot::{
    JointKind, KinematicsData, RobotModel, UrdfDocument, forward_kinematics, gravity_torques,
};
use nalgebra::{DVector, Isometry3, Vector3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

use crate::SimError;
use crate::convert::{isometry_from_pose, pose_from_isometry};

/// How joint motor gains are derived from a joint's URDF `effort` and `velocity` limits.
///
/// Motors are force-based springs: `effort = stiffness · (target - q) - damping · q̇`, clamped
/// to the URDF effort limit, with gravity compensation added to the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorGains {
    /// Position error at which a revolute joint's spring reaches its effort limit, rad
    /// (default 0.01): `stiffness = effort / saturation_error`.
    pub revolute_saturation_rad: f64,
    /// Position error at which a prismatic joint's spring reaches its effort limit, m
    /// (default 0.005).
    pub prismatic_saturation_m: f64,
    /// Fraction of the effort limit spent by damping at the velocity limit (default 1):
    /// `damping = damping_fraction · effort / velocity`.
    pub damping_fraction: f64,
}

impl Default for MotorGains {
    fn default() -> Self {
        Self {
            revolute_saturation_rad: 0.01,
            prismatic_saturation_m: 0.005,
            damping_fraction: 1.0,
        }
    }
}

/// How the simulated robot may be simplified for speed (the default changes nothing). Locked
/// joints and merged links change nothing a task sees; impulse joints change how the joints
/// named give under load, slightly.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotSimplification {
    /// Movable joints held fixed at their start value: the multibody loses their degrees of
    /// freedom; their positions read as that value and commands to them are ignored.
    pub locked_joints: Vec<String>,
    /// Merge links attached by fixed joints into their parents (their frames are still
    /// available through [`SimRobot::world_from_link`]).
    pub merge_fixed_links: bool,
    /// Movable joints simulated outside the multibody: the joint's child link, which must
    /// have no children, is a free rigid body held to its parent by a Rapier impulse joint
    /// with the same axis, limits and motor. A contact on such a link (a finger's on what it
    /// grasps) is then solved between two rigid bodies, without the multibody's
    /// factorisation, and the multibody loses the joint's degree of freedom; the joint itself
    /// is solved by impulses, which give slightly under load.
    pub impulse_joints: Vec<String>,
}

/// How one movable joint is simulated.
#[derive(Clone, Copy, Debug)]
enum DofJoint {
    /// Held at [`DofLink::locked_at`].
    Locked,
    /// A degree of freedom of the multibody.
    Multibody(MultibodyJointHandle),
    /// An impulse joint between its parent's body and its child's.
    Impulse(ImpulseJointHandle),
}

/// One movable joint as simulated.
#[derive(Clone, Copy, Debug)]
struct DofLink {
    joint: DofJoint,
    /// The value a locked joint holds.
    locked_at: f64,
    axis: JointAxis,
    /// Index into the joint's 6 coordinates.
    coordinate: usize,
    stiffness: f64,
    damping: f64,
    max_effort: f64,
}

/// A robot inserted into a Rapier world: its model, its bodies, and the joint motors.
#[derive(Clone, Debug)]
pub struct SimRobot {
    /// The kinematic model read from the same URDF.
    pub model: RobotModel,
    /// Rigid body of each model link, `None` for frame-only links merged by the loader.
    link_bodies: Vec<Option<RigidBodyHandle>>,
    dofs: Vec<DofLink>,
    world_from_base: Isometry3<f64>,
    command: DVector<f64>,
    scratch: KinematicsData,
    /// What the loader changed to make the description simulable.
    pub warnings: Vec<String>,
}

/// Replaces inertia tensors that no rigid body can have (not positive definite, or breaking
/// the triangle inequality `I1 + I2 >= I3`) by an isotropic tensor of the same trace: Rapier's
/// multibody solver diverges on them. The Fetch's finger links are such a case
/// (`ixx = 0.002, iyy = izz = 0`).
fn repair_inertias(robot: &mut urdf_rs::Robot) -> Vec<String> {
    let mut warnings = Vec::new();
    for link in &mut robot.links {
        let i = &mut link.inertial.inertia;
        if link.inertial.mass.value <= 0.0 {
            continue;
        }
        let tensor = nalgebra::Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let mut moments: Vec<f64> = tensor.symmetric_eigenvalues().iter().copied().collect();
        moments.sort_by(f64::total_cmp);
        let valid = moments[0] > 0.0 && moments[0] + moments[1] >= moments[2] * (1.0 - 1e-9);
        if !valid {
            let isotropic = (tensor.trace() / 3.0).max(1e-6);
            warnings.push(format!(
                "link `{}`: inertia [{}, {}, {}] is not physical; simulating it as {isotropic:.3e} kg·m² about every axis",
                link.name, i.ixx, i.iyy, i.izz
            ));
            (i.ixx, i.iyy, i.izz) = (isotropic, isotropic, isotropic);
            (i.ixy, i.ixz, i.iyz) = (0.0, 0.0, 0.0);
        }
    }
    warnings
}

impl SimRobot {
    /// Inserts the robot of `doc` with its root fixed at `world_from_base`, at configuration
    /// `q0` (checked against the limits), commanded to hold `q0`, simplified as
    /// `simplification` says.
    #[allow(
        clippy::too_many_arguments,
        reason = "the world's sets are passed separately"
    )]
    pub fn insert(
        doc: &UrdfDocument,
        world_from_base: Isometry3<f64>,
        q0: &DVector<f64>,
        gains: &MotorGains,
        simplification: &RobotSimplification,
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibodies: &mut MultibodyJointSet,
        impulse_joints: &mut ImpulseJointSet,
    ) -> Result<Self, SimError> {
        let model = doc.model()?;
        model.check_configuration(q0)?;
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            shift: pose_from_isometry(&world_from_base),
            // Convex hulls, not dynamic triangle meshes, for mesh-based links.
            mesh_converter: Some(rapier3d::geometry::MeshConverter::ConvexHull),
            collider_blueprint: ColliderBuilder::default().density(0.0).friction(1.0),
            ..Default::default()
        };
        let mut robot = doc.robot.clone();
        let locked = simplification
            .locked_joints
            .iter()
            .map(|name| Ok((name.clone(), q0[model.dof_of(name)?])))
            .collect::<Result<Vec<_>, SimError>>()?;
        crate::simplify::lock_joints(&mut robot, &locked);
        if simplification.merge_fixed_links {
            crate::simplify::merge_fixed_links(&mut robot);
        }
        let warnings = repair_inertias(&mut robot);
        // Mesh filenames are already absolute paths.
        let mut urdf = UrdfRobot::from_robot(&robot, options, Path::new("/"));
        let mut warnings = warnings;
        fill_missing_colliders(&mut urdf, &robot, &mut warnings);
        // Links and joints of the (possibly simplified) description, by the model's ids.
        let body_links: Vec<usize> = urdf
            .links
            .iter()
            .map(|l| model.link_id(&robot.links[l.urdf_link_index].name))
            .collect::<Result<_, _>>()?;
        let joint_names: Vec<&str> = urdf
            .joints
            .iter()
            .map(|j| robot.joints[j.urdf_joint_index].name.as_str())
            .collect();
        let impulse_names: Vec<&str> = simplification
            .impulse_joints
            .iter()
            .map(String::as_str)
            .collect();
        let handles = insert_links_and_joints(
            urdf,
            &joint_names,
            &impulse_names,
            bodies,
            colliders,
            multibodies,
            impulse_joints,
        )?;

        let mut link_bodies = vec![None; model.links.len()];
        for (link, &handle) in body_links.iter().zip(&handles.links) {
            link_bodies[*link] = Some(handle);
            // A robot under motor control never sleeps: a sleeping multibody ignores new motor
            // targets (the arm would freeze after coming to rest once).
            if let Some(body) = bodies.get_mut(handle) {
                *body.activation_mut() = RigidBodyActivation::cannot_sleep();
            }
        }
        let dofs = dof_links(&model, q0, gains, &locked, |name| {
            joint_names
                .iter()
                .position(|&j| j == name)
                .and_then(|k| handles.joints[k])
        })?;
        let mut robot = Self {
            warnings,
            scratch: KinematicsData::new(&model),
            model,
            link_bodies,
            dofs,
            world_from_base,
            command: q0.clone(),
        };
        robot.set_joint_positions(q0, bodies, multibodies, impulse_joints)?;
        Ok(robot)
    }

    /// Joint positions in configuration order, rad or m.
    pub fn joint_positions(
        &self,
        bodies: &RigidBodySet,
        multibodies: &MultibodyJointSet,
        impulse_joints: &ImpulseJointSet,
    ) -> DVector<f64> {
        DVector::from_iterator(
            self.dofs.len(),
            self.dofs.iter().map(|d| match d.joint {
                DofJoint::Locked => d.locked_at,
                DofJoint::Multibody(handle) => multibodies
                    .get(handle)
                    .and_then(|(mb, link)| mb.link(link))
                    .map_or(0.0, |l| l.joint.coords()[d.coordinate] as f64),
                DofJoint::Impulse(handle) => impulse_joints
                    .get(handle)
                    .and_then(|joint| impulse_frames(joint, bodies))
                    .map_or(0.0, |(f1, f2)| {
                        let relative = f1.inverse() * f2;
                        match d.axis {
                            JointAxis::LinX => relative.translation.x,
                            _ => relative.rotation.scaled_axis().x,
                        }
                    }),
            }),
        )
    }

    /// Joint velocities in configuration order, rad/s or m/s.
    pub fn joint_velocities(
        &self,
        bodies: &RigidBodySet,
        multibodies: &MultibodyJointSet,
        impulse_joints: &ImpulseJointSet,
    ) -> DVector<f64> {
        DVector::from_iterator(
            self.dofs.len(),
            self.dofs.iter().map(|d| match d.joint {
                DofJoint::Locked => 0.0,
                DofJoint::Multibody(handle) => multibodies
                    .get(handle)
                    .and_then(|(mb, link)| mb.link(link).map(|l| mb.joint_velocity(l)[0]))
                    .map_or(0.0, |v| v as f64),
                DofJoint::Impulse(handle) => impulse_joints
                    .get(handle)
                    .and_then(|joint| impulse_joint_velocity(joint, d.axis, bodies))
                    .unwrap_or(0.0),
            }),
        )
    }

    /// Teleports the robot to configuration `q` at rest (checked against the limits) and
    /// commands it to hold there.
    pub fn set_joint_positions(
        &mut self,
        q: &DVector<f64>,
        bodies: &mut RigidBodySet,
        multibodies: &mut MultibodyJointSet,
        impulse_joints: &ImpulseJointSet,
    ) -> Result<(), SimError> {
        self.model.check_configuration(q)?;
        let current = self.joint_positions(bodies, multibodies, impulse_joints);
        for (k, d) in self.dofs.iter().enumerate() {
            let DofJoint::Multibody(handle) = d.joint else {
                continue;
            };
            if let Some((mb, link_id)) = multibodies.get_mut(handle) {
                let Some(link) = mb.link(link_id) else {
                    continue;
                };
                let assembly = link.assembly_id();
                let mut displacement = vec![0.0; mb.ndofs()];
                displacement[assembly] = (q[k] - current[k]) as Real;
                mb.apply_displacements(&displacement);
                mb.generalized_velocity_mut()[assembly] = 0.0;
            }
        }
        if let Some((mb, _)) = self.multibody_handle().and_then(|h| multibodies.get_mut(h)) {
            mb.generalized_velocity_mut().fill(0.0);
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(bodies, true);
        }
        // The impulse joints' children follow their parents, now placed.
        for (k, d) in self.dofs.iter().enumerate() {
            let DofJoint::Impulse(handle) = d.joint else {
                continue;
            };
            let Some(joint) = impulse_joints.get(handle) else {
                continue;
            };
            let Some((parent_frame, _)) = impulse_frames(joint, bodies) else {
                continue;
            };
            let motion = match d.axis {
                JointAxis::LinX => Isometry3::translation(q[k], 0.0, 0.0),
                _ => Isometry3::rotation(Vector3::x() * q[k]),
            };
            let pose =
                parent_frame * motion * isometry_from_pose(&joint.data.local_frame2).inverse();
            if let Some(child) = bodies.get_mut(joint.body2()) {
                child.set_position(pose_from_isometry(&pose), true);
                child.set_linvel(Vector::ZERO, true);
                child.set_angvel(Vector::ZERO, true);
            }
        }
        // Mark the moved links as user-modified so that Rapier moves their colliders before
        // the next collision detection; otherwise the first step still sees the links where
        // they were (at q = 0) and they strike whatever is there.
        for handle in self.link_bodies.iter().flatten() {
            if let Some(body) = bodies.get_mut(*handle) {
                let pose = *body.position();
                body.set_position(pose, true);
            }
        }
        self.command = q.clone();
        Ok(())
    }

    /// A joint of the multibody, if any joint is in it.
    fn multibody_handle(&self) -> Option<MultibodyJointHandle> {
        self.dofs.iter().find_map(|d| match d.joint {
            DofJoint::Multibody(handle) => Some(handle),
            _ => None,
        })
    }

    /// Sets the commanded configuration, clamped to the joint limits; every value must be
    /// finite.
    pub fn set_command(&mut self, q: &DVector<f64>) -> Result<(), SimError> {
        if q.len() != self.model.n_dof() {
            return Err(clearbench_robot::RobotError::ConfigurationSize {
                got: q.len(),
                expected: self.model.n_dof(),
            }
            .into());
        }
        for (joint, &value) in self.model.movable_joints().zip(q.iter()) {
            if !value.is_finite() {
                return Err(SimError::NonFinite {
                    what: format!("command for joint `{}`", joint.name),
                    value,
                });
            }
        }
        self.command = DVector::from_iterator(
            q.len(),
            self.model
                .movable_joints()
                .zip(q.iter())
                .map(|(j, &v)| v.clamp(j.lower, j.upper)),
        );
        Ok(())
    }

    /// Limits the effort of the movable joint `joint` to `max_effort` (N or N·m), at most its
    /// URDF effort limit: how a gripper squeezes with a chosen force.
    pub fn set_effort_limit(&mut self, joint: &str, max_effort: f64) -> Result<(), SimError> {
        let dof = self.model.dof_of(joint)?;
        if !max_effort.is_finite() || max_effort < 0.0 {
            return Err(SimError::NonFinite {
                what: format!("effort limit for joint `{joint}`"),
                value: max_effort,
            });
        }
        let urdf_limit = self.model.movable_joint(dof).effort;
        self.dofs[dof].max_effort = max_effort.min(urdf_limit);
        Ok(())
    }

    /// The commanded configuration.
    pub fn command(&self) -> &DVector<f64> {
        &self.command
    }

    /// Updates every motor's target for this step: the command plus the spring offset that
    /// compensates gravity at the measured configuration.
    pub fn update_motors(
        &mut self,
        gravity: &Vector3<f64>,
        bodies: &RigidBodySet,
        multibodies: &mut MultibodyJointSet,
        impulse_joints: &mut ImpulseJointSet,
    ) {
        let q = self.joint_positions(bodies, multibodies, impulse_joints);
        forward_kinematics(&self.model, &self.world_from_base, &q, &mut self.scratch);
        let hold = gravity_torques(&self.model, &self.scratch, gravity);
        for (k, d) in self.dofs.iter().enumerate() {
            let motor = JointMotor {
                target_pos: (self.command[k] + hold[k] / d.stiffness) as Real,
                stiffness: d.stiffness as Real,
                damping: d.damping as Real,
                max_force: d.max_effort as Real,
                ..Default::default()
            };
            let data = match d.joint {
                DofJoint::Locked => continue,
                DofJoint::Multibody(handle) => {
                    let Some(link) = multibodies
                        .get_mut(handle)
                        .and_then(|(mb, link_id)| mb.link_mut(link_id))
                    else {
                        continue;
                    };
                    &mut link.joint.data
                }
                DofJoint::Impulse(handle) => {
                    // Every mutable access to an impulse joint makes Rapier lay out its joint
                    // constraints anew, so a motor that holds its setting is left alone.
                    let unchanged = impulse_joints
                        .get(handle)
                        .and_then(|joint| joint.data.motor(d.axis))
                        .is_some_and(|m| same_setting(m, &motor));
                    let Some(joint) = impulse_joints.get_mut(handle, false).filter(|_| !unchanged)
                    else {
                        continue;
                    };
                    &mut joint.data
                }
            };
            data.set_motor_model(d.axis, MotorModel::ForceBased)
                .set_motor_position(d.axis, motor.target_pos, motor.stiffness, motor.damping)
                .set_motor_max_force(d.axis, motor.max_force);
        }
    }

    /// Pose of the named link in the world.
    ///
    /// Links with a rigid body are read from the physics state; frame-only links (camera
    /// frames) are placed from their nearest ancestor body through the kinematic model.
    pub fn world_from_link(
        &mut self,
        name: &str,
        bodies: &RigidBodySet,
        multibodies: &MultibodyJointSet,
        impulse_joints: &ImpulseJointSet,
    ) -> Result<Isometry3<f64>, SimError> {
        let link = self.model.link_id(name)?;
        let mut ancestor = link;
        while self.link_bodies[ancestor].is_none() {
            match self.model.links[ancestor].parent_joint {
                Some(j) => ancestor = self.model.joints[j].parent,
                None => break,
            }
        }
        let world_from_ancestor = self.link_bodies[ancestor]
            .and_then(|h| bodies.get(h))
            .map(|b| isometry_from_pose(b.position()));
        if let (true, Some(pose)) = (ancestor == link, world_from_ancestor) {
            return Ok(pose);
        }
        let q = self.joint_positions(bodies, multibodies, impulse_joints);
        forward_kinematics(&self.model, &self.world_from_base, &q, &mut self.scratch);
        let model_pose = |l: usize| self.scratch.world_from_link[l];
        Ok(match world_from_ancestor {
            Some(pose) => pose * model_pose(ancestor).inverse() * model_pose(link),
            None => model_pose(link),
        })
    }

    /// Colliders attached to the named link's rigid body (0 for frame-only links).
    pub fn collider_count(&self, link: &str, bodies: &RigidBodySet) -> Result<usize, SimError> {
        let id = self.model.link_id(link)?;
        Ok(self.link_bodies[id]
            .and_then(|h| bodies.get(h))
            .map_or(0, |b| b.colliders().len()))
    }
}

/// A mesh that exists but does not load yields no collider in rapier3d-urdf: replaces each
/// such hole with a box of the link's inertia, and says so in `warnings`.
fn fill_missing_colliders(
    urdf: &mut UrdfRobot,
    robot: &urdf_rs::Robot,
    warnings: &mut Vec<String>,
) {
    for link in &mut urdf.links {
        let source = &robot.links[link.urdf_link_index];
        let missing = source.collision.len().saturating_sub(link.colliders.len());
        if missing > 0 {
            let half =
                clearbench_robot::inertia_box_size(&source.inertial).map(|s| (s / 2.0) as Real);
            let o = &source.inertial.origin;
            let centre = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(o.xyz.0[0], o.xyz.0[1], o.xyz.0[2]),
                nalgebra::UnitQuaternion::from_euler_angles(o.rpy.0[0], o.rpy.0[1], o.rpy.0[2]),
            );
            warnings.push(format!(
                "link `{}`: {missing} collision mesh(es) could not be loaded; using a box of the link's inertia",
                source.name
            ));
            link.colliders.push(rapier3d_urdf::UrdfCollider {
                collider: ColliderBuilder::cuboid(half[0], half[1], half[2])
                    .position(pose_from_isometry(&centre))
                    .density(0.0)
                    .friction(1.0)
                    .build(),
                visual: None,
            });
        }
    }
}

/// The simulated joint of each configuration coordinate: its multibody or impulse joint
/// (`joint_of` by name; none where `locked`), its axis and its motor's gains.
fn dof_links(
    model: &RobotModel,
    q0: &DVector<f64>,
    gains: &MotorGains,
    locked: &[(String, f64)],
    joint_of: impl Fn(&str) -> Option<DofJoint>,
) -> Result<Vec<DofLink>, SimError> {
    let mut dofs = Vec::with_capacity(model.n_dof());
    for (dof, joint) in model.movable_joints().enumerate() {
        let simulated = if locked.iter().any(|(name, _)| *name == joint.name) {
            DofJoint::Locked
        } else {
            joint_of(&joint.name).ok_or_else(|| SimError::UnknownBody {
                name: format!("simulated joint for `{}`", joint.name),
                valid: Vec::new(),
            })?
        };
        let prismatic = joint.kind == JointKind::Prismatic;
        let saturation = if prismatic {
            gains.prismatic_saturation_m
        } else {
            gains.revolute_saturation_rad
        };
        dofs.push(DofLink {
            joint: simulated,
            locked_at: q0[dof],
            axis: if prismatic {
                JointAxis::LinX
            } else {
                JointAxis::AngX
            },
            coordinate: if prismatic { 0 } else { 3 },
            stiffness: joint.effort / saturation,
            damping: gains.damping_fraction * joint.effort / joint.velocity.max(1e-6)
                + joint.damping,
            max_effort: joint.effort,
        });
    }
    Ok(dofs)
}

/// The world frames of an impulse joint's two ends, on its parent and on its child.
fn impulse_frames(
    joint: &ImpulseJoint,
    bodies: &RigidBodySet,
) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
    let (parent, child) = (bodies.get(joint.body1())?, bodies.get(joint.body2())?);
    Some(frames_of(joint, parent, child))
}

fn frames_of(
    joint: &ImpulseJoint,
    parent: &RigidBody,
    child: &RigidBody,
) -> (Isometry3<f64>, Isometry3<f64>) {
    (
        isometry_from_pose(parent.position()) * isometry_from_pose(&joint.data.local_frame1),
        isometry_from_pose(child.position()) * isometry_from_pose(&joint.data.local_frame2),
    )
}

/// The rate of an impulse joint's coordinate along or about its `axis` (the joint frame's x):
/// the child's velocity relative to the parent's.
fn impulse_joint_velocity(
    joint: &ImpulseJoint,
    axis: JointAxis,
    bodies: &RigidBodySet,
) -> Option<f64> {
    let (parent, child) = (bodies.get(joint.body1())?, bodies.get(joint.body2())?);
    let (parent_frame, child_frame) = frames_of(joint, parent, child);
    let x = parent_frame.rotation * Vector3::x();
    let relative = match axis {
        JointAxis::LinX => {
            let at = crate::convert::vector(&child_frame.translation.vector);
            child.velocity_at_point(at) - parent.velocity_at_point(at)
        }
        _ => child.angvel() - parent.angvel(),
    };
    Some(x.dot(&Vector3::new(
        relative.x as f64,
        relative.y as f64,
        relative.z as f64,
    )))
}

/// Whether motor `a` already has `b`'s force-based setting (target, gains, force limit).
fn same_setting(a: &JointMotor, b: &JointMotor) -> bool {
    a.model == MotorModel::ForceBased
        && a.target_pos == b.target_pos
        && a.target_vel == 0.0
        && a.stiffness == b.stiffness
        && a.damping == b.damping
        && a.max_force == b.max_force
}

/// A robot's bodies and joints once inserted: each link's body, in the order of
/// [`UrdfRobot::links`], and each joint's handle, in the order of [`UrdfRobot::joints`]
/// (`None` where the multibody refused the joint).
struct InsertedRobot {
    links: Vec<RigidBodyHandle>,
    joints: Vec<Option<DofJoint>>,
}

/// Inserts the links of `urdf` and its joints: those whose URDF name (`joint_names`, in
/// the order of `urdf.joints`) is in `impulse` as impulse joints, the others into one
/// multibody without self-contacts. With impulse joints, every robot collider is put in a
/// collision group of its own, so that no two of the robot's links touch either way.
fn insert_links_and_joints(
    urdf: UrdfRobot,
    joint_names: &[&str],
    impulse: &[&str],
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    multibodies: &mut MultibodyJointSet,
    impulse_joints: &mut ImpulseJointSet,
) -> Result<InsertedRobot, SimError> {
    for name in impulse {
        if !joint_names.contains(name) {
            return Err(SimError::Simplification(format!(
                "no joint `{name}` to simulate as an impulse joint; the joints are: {}",
                joint_names.join(", ")
            )));
        }
    }
    // Every link at or below an impulse joint's child is a free body: a multibody joint
    // there would make it a second multibody's root.
    let mut free = vec![false; urdf.links.len()];
    let mut grew = true;
    while grew {
        grew = false;
        for (joint, name) in urdf.joints.iter().zip(joint_names) {
            if (impulse.contains(name) || free[joint.link1]) && !free[joint.link2] {
                free[joint.link2] = true;
                grew = true;
            }
        }
    }
    for (joint, name) in urdf.joints.iter().zip(joint_names) {
        if free[joint.link1] && !impulse.contains(name) {
            return Err(SimError::Simplification(format!(
                "joint `{name}` hangs below an impulse joint and must be one too"
            )));
        }
    }
    let robot_only = (!impulse.is_empty())
        .then(|| InteractionGroups::new(Group::GROUP_1, !Group::GROUP_1, InteractionTestMode::And));
    let links: Vec<RigidBodyHandle> = urdf
        .links
        .into_iter()
        .map(|link| {
            let body = bodies.insert(link.body);
            for collider in link.colliders {
                let mut collider = collider.collider;
                if let Some(groups) = robot_only {
                    collider.set_collision_groups(groups);
                }
                colliders.insert_with_parent(collider, body, bodies);
            }
            body
        })
        .collect();
    let joints = urdf
        .joints
        .into_iter()
        .zip(joint_names)
        .map(|(joint, name)| {
            let (parent, child) = (links[joint.link1], links[joint.link2]);
            if impulse.contains(name) {
                let mut data = joint.joint;
                data.set_contacts_enabled(false);
                return Some(DofJoint::Impulse(
                    impulse_joints.insert(parent, child, data, false),
                ));
            }
            let handle = multibodies.insert(parent, child, joint.joint, false)?;
            if let Some((multibody, _)) = multibodies.get_mut(handle) {
                multibody.set_self_contacts_enabled(false);
            }
            Some(DofJoint::Multibody(handle))
        })
        .collect();
    Ok(InsertedRobot { links, joints })
}
