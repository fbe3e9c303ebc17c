//! The immutable robot description: links, joints, limits and mass properties.

use std::collections::HashMap;

use nalgebra::{DVector, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::RobotError;

/// How a joint moves its child link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// Rigid connection, no degree of freedom.
    Fixed,
    /// Rotation about the axis within `[lower, upper]` rad.
    Revolute,
    /// Unlimited rotation about the axis.
    Continuous,
    /// Translation along the axis within `[lower, upper]` m.
    Prismatic,
}

impl JointKind {
    /// Whether the joint has a degree of freedom.
    pub fn is_movable(self) -> bool {
        self != JointKind::Fixed
    }

    /// The URDF spelling of this joint type.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Fixed => "fixed",
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        }
    }
}

/// One joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Joint name, unique in the model.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Index of the parent link in [`RobotModel::links`].
    pub parent: usize,
    /// Index of the child link in [`RobotModel::links`].
    pub child: usize,
    /// The joint frame in the parent link frame (URDF `<origin>`).
    pub parent_from_joint: Isometry3<f64>,
    /// Unit axis in the joint frame (URDF `<axis>`, default x).
    pub axis: Unit<Vector3<f64>>,
    /// Lower position limit, rad or m (`-inf` for continuous joints).
    pub lower: f64,
    /// Upper position limit, rad or m (`+inf` for continuous joints).
    pub upper: f64,
    /// Effort limit, N·m or N (URDF `<limit effort>`).
    pub effort: f64,
    /// Velocity limit, rad/s or m/s (URDF `<limit velocity>`).
    pub velocity: f64,
    /// Viscous damping, N·m·s/rad or N·s/m (URDF `<dynamics damping>`, default 0).
    pub damping: f64,
    /// Index of this joint's coordinate in a configuration vector, `None` for fixed joints.
    pub dof: Option<usize>,
}

impl Joint {
    /// The child link frame in the parent link frame at joint position `q` (rad or m).
    pub fn parent_from_child(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => self.parent_from_joint,
            JointKind::Revolute | JointKind::Continuous => {
                self.parent_from_joint * UnitQuaternion::from_axis_angle(&self.axis, q)
            }
            JointKind::Prismatic => {
                self.parent_from_joint * Translation3::from(self.axis.into_inner() * q)
            }
        }
    }
}

/// One link of the tree with its mass properties.
#[derive(Clone, Debug)]
pub struct Link {
    /// Link name, unique in the model.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass and inertia frame in the link frame (URDF `<inertial><origin>`).
    pub link_from_inertial: Isometry3<f64>,
    /// Inertia tensor about the centre of mass in the inertial frame, kg·m².
    pub inertia: Matrix3<f64>,
    /// Index of the joint whose child this link is, `None` for the root.
    pub parent_joint: Option<usize>,
}

/// A kinematic tree read from a URDF: the description, without any per-configuration state.
///
/// Configurations are vectors with one coordinate per movable joint, in URDF order
/// ([`RobotModel::movable_joints`]).
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// Robot name (URDF `<robot name>`).
    pub name: String,
    /// Links, in URDF order.
    pub links: Vec<Link>,
    /// Joints, in URDF order.
    pub joints: Vec<Joint>,
    /// Index of the root link.
    pub root: usize,
    /// Joint indices ordered from the root to the leaves (parents before children).
    topological_order: Vec<usize>,
    /// Joint index of each configuration coordinate.
    movable: Vec<usize>,
    /// Per link: itself and every link below it.
    subtrees: Vec<Vec<usize>>,
    link_index: HashMap<String, usize>,
    joint_index: HashMap<String, usize>,
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// The error of a URDF from `origin` that does not describe a robot.
fn invalid(origin: &str, message: String) -> RobotError {
    RobotError::Invalid {
        origin: origin.to_owned(),
        message,
    }
}

/// A link of a URDF from `origin`, its inertial checked; its parent joint is set later.
fn link_from_urdf(link: &urdf_rs::Link, origin: &str) -> Result<Link, RobotError> {
    let invalid = |message: String| invalid(origin, message);
    let inertial = &link.inertial;
    let it = &inertial.inertia;
    let numbers = [
        inertial.mass.value,
        it.ixx,
        it.ixy,
        it.ixz,
        it.iyy,
        it.iyz,
        it.izz,
    ];
    if !all_finite(&numbers)
        || !all_finite(&inertial.origin.xyz.0)
        || !all_finite(&inertial.origin.rpy.0)
    {
        return Err(invalid(format!(
            "link `{}`: inertial holds a value that is not a finite number",
            link.name
        )));
    }
    if inertial.mass.value < 0.0 {
        return Err(invalid(format!(
            "link `{}`: negative mass {}",
            link.name, inertial.mass.value
        )));
    }
    Ok(Link {
        name: link.name.clone(),
        mass: inertial.mass.value,
        link_from_inertial: pose(&inertial.origin),
        inertia: Matrix3::new(
            it.ixx, it.ixy, it.ixz, it.ixy, it.iyy, it.iyz, it.ixz, it.iyz, it.izz,
        ),
        parent_joint: None,
    })
}

/// A joint of a URDF from `origin` between links `parent` and `child`, its numbers, axis and
/// limits checked; its configuration coordinate is set later.
fn joint_from_urdf(
    j: &urdf_rs::Joint,
    parent: usize,
    child: usize,
    origin: &str,
) -> Result<Joint, RobotError> {
    let invalid = |message: String| invalid(origin, message);
    let kind = match &j.joint_type {
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        other => {
            return Err(invalid(format!(
                "joint `{}`: type {other:?} is not supported (fixed, revolute, continuous, prismatic are)",
                j.name
            )));
        }
    };
    let numbers = [
        j.limit.lower,
        j.limit.upper,
        j.limit.effort,
        j.limit.velocity,
    ];
    if !all_finite(&numbers)
        || !all_finite(&j.origin.xyz.0)
        || !all_finite(&j.origin.rpy.0)
        || !all_finite(&j.axis.xyz.0)
    {
        return Err(invalid(format!(
            "joint `{}`: origin, axis or limit holds a value that is not a finite number",
            j.name
        )));
    }
    let axis = Unit::try_new(Vector3::from(j.axis.xyz.0), 1e-12);
    let axis = match (axis, kind.is_movable()) {
        (Some(axis), _) => axis,
        (None, false) => Vector3::x_axis(),
        (None, true) => {
            return Err(invalid(format!("joint `{}`: axis is zero", j.name)));
        }
    };
    let (lower, upper) = match kind {
        JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        JointKind::Fixed => (0.0, 0.0),
        JointKind::Revolute | JointKind::Prismatic => {
            if j.limit.lower > j.limit.upper {
                return Err(invalid(format!(
                    "joint `{}`: lower limit {} is above upper limit {}",
                    j.name, j.limit.lower, j.limit.upper
                )));
            }
            (j.limit.lower, j.limit.upper)
        }
    };
    Ok(Joint {
        name: j.name.clone(),
        kind,
        parent,
        child,
        parent_from_joint: pose(&j.origin),
        axis,
        lower,
        upper,
        effort: j.limit.effort,
        velocity: j.limit.velocity,
        damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
        dof: None,
    })
}

/// The one link that is no joint's child.
fn root_link(links: &[Link], origin: &str) -> Result<usize, RobotError> {
    let roots: Vec<usize> = (0..links.len())
        .filter(|&l| links[l].parent_joint.is_none())
        .collect();
    match roots.as_slice() {
        [root] => Ok(*root),
        [] => Err(invalid(
            origin,
            "the joints form a cycle: no root link".into(),
        )),
        many => {
            let names: Vec<&str> = many.iter().map(|&l| links[l].name.as_str()).collect();
            Err(invalid(
                origin,
                format!(
                    "the links form {} separate trees (roots: {})",
                    many.len(),
                    names.join(", ")
                ),
            ))
        }
    }
}

/// The joints breadth-first from `root`: parents are placed before their children.
fn topological_order(
    links: &[Link],
    joints: &[Joint],
    root: usize,
    origin: &str,
) -> Result<Vec<usize>, RobotError> {
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for (i, j) in joints.iter().enumerate() {
        children[j.parent].push(i);
    }
    let mut order = Vec::with_capacity(joints.len());
    let mut frontier = vec![root];
    while let Some(link) = frontier.pop() {
        for &j in &children[link] {
            order.push(j);
            frontier.push(joints[j].child);
        }
    }
    if order.len() != joints.len() {
        return Err(invalid(
            origin,
            "some links are not reachable from the root (the joints form a cycle)".into(),
        ));
    }
    Ok(order)
}

impl RobotModel {
    /// Builds the model from a parsed URDF; `origin` names the source in error messages.
    pub fn from_urdf(robot: &urdf_rs::Robot, origin: &str) -> Result<Self, RobotError> {
        let invalid = |message: String| invalid(origin, message);
        if robot.links.is_empty() {
            return Err(invalid("the robot has no links".into()));
        }
        let mut link_index = HashMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for (i, link) in robot.links.iter().enumerate() {
            if link_index.insert(link.name.clone(), i).is_some() {
                return Err(invalid(format!("link `{}` is defined twice", link.name)));
            }
            links.push(link_from_urdf(link, origin)?);
        }

        let mut joint_index = HashMap::new();
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut movable = Vec::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if joint_index.insert(j.name.clone(), i).is_some() {
                return Err(invalid(format!("joint `{}` is defined twice", j.name)));
            }
            let find = |name: &str, role: &str| {
                link_index.get(name).copied().ok_or_else(|| {
                    invalid(format!(
                        "joint `{}`: {role} link `{name}` does not exist",
                        j.name
                    ))
                })
            };
            let (parent, child) = (
                find(&j.parent.link, "parent")?,
                find(&j.child.link, "child")?,
            );
            let mut joint = joint_from_urdf(j, parent, child, origin)?;
            if links[child].parent_joint.is_some() {
                return Err(invalid(format!(
                    "link `{}` is the child of more than one joint",
                    j.child.link
                )));
            }
            links[child].parent_joint = Some(i);
            joint.dof = joint.kind.is_movable().then(|| {
                movable.push(i);
                movable.len() - 1
            });
            joints.push(joint);
        }

        let root = root_link(&links, origin)?;
        let topological_order = topological_order(&links, &joints, root, origin)?;
        // Subtrees, leaves first: a link's subtree is itself plus its children's subtrees.
        let mut subtrees: Vec<Vec<usize>> = (0..links.len()).map(|l| vec![l]).collect();
        for &j in topological_order.iter().rev() {
            let (parent, child) = (joints[j].parent, joints[j].child);
            let below = subtrees[child].clone();
            subtrees[parent].extend(below);
        }

        Ok(Self {
            name: robot.name.clone(),
            links,
            joints,
            root,
            topological_order,
            movable,
            subtrees,
            link_index,
            joint_index,
        })
    }

    /// Number of configuration coordinates (movable joints).
    pub fn n_dof(&self) -> usize {
        self.movable.len()
    }

    /// Joint indices ordered from the root to the leaves.
    pub fn topological_order(&self) -> &[usize] {
        &self.topological_order
    }

    /// The movable joints, in configuration order.
    pub fn movable_joints(&self) -> impl ExactSizeIterator<Item = &Joint> {
        self.movable.iter().map(|&j| &self.joints[j])
    }

    /// Index of the link called `name`.
    pub fn link_id(&self, name: &str) -> Result<usize, RobotError> {
        self.link_index
            .get(name)
            .copied()
            .ok_or_else(|| RobotError::UnknownLink {
                name: name.to_owned(),
                valid: self.links.iter().map(|l| l.name.clone()).collect(),
            })
    }

    /// Index of the joint called `name`.
    pub fn joint_id(&self, name: &str) -> Option<usize> {
        self.joint_index.get(name).copied()
    }

    /// The configuration coordinate of the movable joint called `name`.
    pub fn dof_of(&self, name: &str) -> Result<usize, RobotError> {
        self.joint_id(name)
            .and_then(|j| self.joints[j].dof)
            .ok_or_else(|| RobotError::UnknownJoint {
                name: name.to_owned(),
                valid: self.movable_joints().map(|j| j.name.clone()).collect(),
            })
    }

    /// Indices of `link` and every link below it (computed once with the model).
    pub fn subtree_links(&self, link: usize) -> &[usize] {
        &self.subtrees[link]
    }

    /// The movable joint of configuration coordinate `dof`.
    ///
    /// # Panics
    /// If `dof >= n_dof()`.
    pub fn movable_joint(&self, dof: usize) -> &Joint {
        &self.joints[self.movable[dof]]
    }

    /// The all-zero configuration.
    pub fn zero_configuration(&self) -> DVector<f64> {
        DVector::zeros(self.n_dof())
    }

    /// A configuration with the named joints set and all others at 0.
    ///
    /// Each value is checked: the joint must exist and be movable, the value finite and within
    /// the joint's limits.
    pub fn configuration_from_named<'a>(
        &self,
        values: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<DVector<f64>, RobotError> {
        let mut q = self.zero_configuration();
        for (name, value) in values {
            let dof = self.dof_of(name)?;
            self.check_value(&self.joints[self.movable[dof]], value)?;
            q[dof] = value;
        }
        Ok(q)
    }

    /// Checks that `q` has one finite value within limits per movable joint.
    pub fn check_configuration(&self, q: &DVector<f64>) -> Result<(), RobotError> {
        if q.len() != self.n_dof() {
            return Err(RobotError::ConfigurationSize {
                got: q.len(),
                expected: self.n_dof(),
            });
        }
        self.movable_joints()
            .zip(q.iter())
            .try_for_each(|(joint, &value)| self.check_value(joint, value))
    }

    fn check_value(&self, joint: &Joint, value: f64) -> Result<(), RobotError> {
        if !value.is_finite() {
            return Err(RobotError::NonFinite {
                joint: joint.name.clone(),
                value,
            });
        }
        if value < joint.lower || value > joint.upper {
            return Err(RobotError::OutOfLimits {
                joint: joint.name.clone(),
                value,
                lower: joint.lower,
                upper: joint.upper,
            });
        }
        Ok(())
    }
}
