//! Grasp, place and pour planning from an object's estimated pose and scale.
//!
//! The paper's robot grasps "with the approaching direction orthogonal to the object's
//! symmetry axis and the grasp location at the object's centre", places the object upright on
//! the target with a 2 cm offset, and pours by keeping the cup upright above the bowl, then
//! tilting it. Poses here are of the Fetch's `gripper_link`: x is the approach direction, the
//! fingers close along y.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::RobotError;

/// An object as perception reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectEstimate {
    /// Name, for messages.
    pub name: String,
    /// Pose of the canonical frame (z the symmetry axis, origin the bounding-box centre).
    pub world_from_object: Isometry3<f64>,
    /// 3D scale `[x, y, z]`, m.
    pub size_m: [f64; 3],
}

impl ObjectEstimate {
    fn axis(&self) -> Vector3<f64> {
        self.world_from_object.rotation * Vector3::z()
    }

    fn centre(&self) -> Point3<f64> {
        Point3::from(self.world_from_object.translation.vector)
    }

    fn radius(&self) -> f64 {
        0.5 * self.size_m[0].max(self.size_m[1])
    }
}

/// Parameters of grasp planning.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspParams {
    /// Widest object the gripper can close on, m (default 0.10, the Fetch's stroke).
    pub stroke_m: f64,
    /// Distance of the pre-grasp pose back along the approach, m (default 0.10).
    pub approach_m: f64,
    /// Height of the lift after closing, m (default 0.10).
    pub lift_m: f64,
    /// Free space required around the approach path, m (default 0.02).
    pub clearance_m: f64,
    /// Approach directions tried around the symmetry axis (default 16).
    pub candidates: usize,
    /// Height of the surface the object stands on, m, if known (default `None`).
    pub support_z_m: Option<f64>,
    /// Least height of the grasp point above that surface, m (default 0.055: the Fetch's
    /// wrist, 4.5 cm in radius, stays clear of the table). Short objects are grasped above
    /// their centre, along their axis, to keep it.
    pub min_grasp_height_m: f64,
    /// Where along the object's height the fingers close, from its bottom (default 0.5, the
    /// paper's centre grasp). Objects whose mass sits high, like wine glasses, are better
    /// held above their centre of mass: held below it, they tip about the fingers.
    pub height_fraction: f64,
}

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            stroke_m: 0.10,
            approach_m: 0.10,
            lift_m: 0.10,
            clearance_m: 0.02,
            candidates: 16,
            support_z_m: None,
            min_grasp_height_m: 0.055,
            height_fraction: 0.5,
        }
    }
}

/// A planned side grasp.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspPlan {
    /// Unit approach direction in the world, orthogonal to the symmetry axis.
    pub approach: Vector3<f64>,
    /// Gripper pose `approach_m` before the grasp.
    pub pre_grasp: Isometry3<f64>,
    /// Gripper pose at the grasp: centred on the object.
    pub grasp: Isometry3<f64>,
    /// Gripper pose after lifting.
    pub lift: Isometry3<f64>,
    /// The object in the gripper frame while held.
    pub gripper_from_object: Isometry3<f64>,
}

/// Gripper orientation approaching along `approach` with the object's `axis` as gripper z.
fn gripper_rotation(approach: &Vector3<f64>, axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    let x = approach.normalize();
    let y = axis.cross(&x).normalize();
    let z = x.cross(&y);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]))
}

/// Distance from point `p` to the segment `a`–`b`.
fn distance_to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

/// Plans a side grasp of `target` at its centre, approaching orthogonally to its symmetry
/// axis from the direction that best faces `robot_base` (world position), among candidates
/// whose approach path keeps `clearance_m` from `obstacles` and for which `reachable(pose)`
/// holds for the pre-grasp, grasp and lift poses.
pub fn plan_side_grasp(
    target: &ObjectEstimate,
    obstacles: &[ObjectEstimate],
    robot_base: &Point3<f64>,
    params: &GraspParams,
    reachable: &mut dyn FnMut(&Isometry3<f64>) -> bool,
) -> Result<GraspPlan, RobotError> {
    let width = target.size_m[0].max(target.size_m[1]);
    if width > params.stroke_m {
        return Err(RobotError::TooWide {
            object: target.name.clone(),
            width_m: width,
            stroke_m: params.stroke_m,
        });
    }
    let axis = target.axis();
    let mut centre = target.centre() + axis * ((params.height_fraction - 0.5) * target.size_m[2]);
    if let Some(support) = params.support_z_m {
        // Raise the grasp point along the axis until it clears the surface (upright objects).
        let lack = support + params.min_grasp_height_m - centre.z;
        if lack > 0.0 && axis.z > 0.5 {
            let half_height = target.size_m[2] / 2.0;
            centre += axis * (lack / axis.z).min(half_height * 0.8);
        }
    }
    // A basis of the plane orthogonal to the axis, `u` facing away from the robot.
    let away = centre - robot_base;
    let away_in_plane = away - axis * away.dot(&axis);
    let u = Unit::try_new(away_in_plane, 1e-9)
        .map(Unit::into_inner)
        .unwrap_or_else(|| axis.cross(&Vector3::x()).normalize());
    let v = axis.cross(&u);
    let mut order: Vec<(f64, Vector3<f64>)> = (0..params.candidates.max(1))
        .map(|k| {
            let angle = std::f64::consts::TAU * k as f64 / params.candidates.max(1) as f64;
            let a = u * angle.cos() + v * angle.sin();
            (-a.dot(&u), a)
        })
        .collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0));

    let (mut blocked, mut unreachable) = (0, 0);
    for (_, approach) in order {
        let rotation = gripper_rotation(&approach, &axis);
        let grasp = Isometry3::from_parts(Translation3::from(centre.coords), rotation);
        let pre_grasp = Isometry3::from_parts(
            Translation3::from(centre.coords - approach * params.approach_m),
            rotation,
        );
        let lift = Isometry3::from_parts(
            Translation3::from(centre.coords + Vector3::z() * params.lift_m),
            rotation,
        );
        let start = Point3::from(pre_grasp.translation.vector);
        let clear = obstacles.iter().all(|o| {
            distance_to_segment(&o.centre(), &start, &centre) > o.radius() + params.clearance_m
        });
        if !clear {
            blocked += 1;
            continue;
        }
        if !(reachable(&pre_grasp) && reachable(&grasp) && reachable(&lift)) {
            unreachable += 1;
            continue;
        }
        return Ok(GraspPlan {
            approach,
            pre_grasp,
            grasp,
            lift,
            gripper_from_object: grasp.inverse() * target.world_from_object,
        });
    }
    Err(RobotError::NoGrasp {
        object: target.name.clone(),
        reason: format!(
            "{blocked} approach directions blocked by other objects, {unreachable} out of reach"
        ),
    })
}

/// The held object upright with its centre at `centre`, keeping the yaw it had in the hand.
fn upright_at(grasp: &GraspPlan, centre: &Point3<f64>) -> Isometry3<f64> {
    let held_yaw = (grasp.grasp * grasp.gripper_from_object)
        .rotation
        .euler_angles()
        .2;
    Isometry3::from_parts(
        Translation3::from(centre.coords),
        UnitQuaternion::from_euler_angles(0.0, 0.0, held_yaw),
    )
}

/// Where and how to put a held object down.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacePlan {
    /// Gripper pose above the place pose.
    pub pre_place: Isometry3<f64>,
    /// Gripper pose with the object's bottom `offset_m` above the surface.
    pub place: Isometry3<f64>,
    /// Gripper pose after opening and backing off along the approach.
    pub retreat: Isometry3<f64>,
}

/// Places the object held as in `grasp` upright at `target` (a point on the surface) with
/// its estimated bottom `offset_m` above it (the paper uses 2 cm).
pub fn plan_place(
    grasp: &GraspPlan,
    object_size_m: [f64; 3],
    target: &Point3<f64>,
    offset_m: f64,
    retreat_m: f64,
) -> PlacePlan {
    let world_from_object = upright_at(
        grasp,
        &Point3::new(
            target.x,
            target.y,
            target.z + object_size_m[2] / 2.0 + offset_m,
        ),
    );
    let place = world_from_object * grasp.gripper_from_object.inverse();
    let pre_place = Translation3::new(0.0, 0.0, 0.08) * place;
    let retreat = place * Translation3::new(-retreat_m, 0.0, 0.0);
    PlacePlan {
        pre_place,
        place,
        retreat,
    }
}

/// What the fingers of a closed gripper measure: each finger's joint position (its opening
/// from the gripper's centre plane), m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerReading {
    /// The right finger, on the gripper's +y side.
    pub right_m: f64,
    /// The left finger, on the gripper's −y side.
    pub left_m: f64,
}

/// A grasp as its fingers measured it: the robot's own evidence of where the object sits in
/// the hand, which the place and the pour use instead of the planned grasp.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspCheck {
    /// Distance between the finger faces, m.
    pub width_m: f64,
    /// The held object's centre along the gripper's y, midway between the faces, m.
    pub offset_m: f64,
    /// The planned grasp with the object moved to the measured offset in the hand.
    pub grasp: GraspPlan,
}

/// Narrowest grip, as a share of the estimated width, that still counts as holding the object
/// as planned: the cups' walls taper and curve, so their width at the grasp height is at least
/// 70 % of the widest, and the rest leaves room for the estimate's scale error.
pub const MIN_GRIP_WIDTH_SHARE: f64 = 0.6;

/// Checks a closed grasp of `estimate` by its fingers' `reading` (faces `face_inset_m` beyond
/// the joint positions): fails when the fingers closed well inside the estimated width (on
/// nothing, or not around the object), and otherwise moves the held object to where the
/// fingers centre it.
pub fn check_grasp(
    grasp: &GraspPlan,
    estimate: &ObjectEstimate,
    reading: FingerReading,
    face_inset_m: f64,
) -> Result<GraspCheck, RobotError> {
    let faces = [
        reading.right_m + face_inset_m,
        reading.left_m + face_inset_m,
    ];
    let width_m = faces[0] + faces[1];
    let estimated = estimate.size_m[0].max(estimate.size_m[1]);
    if !(width_m.is_finite() && width_m >= MIN_GRIP_WIDTH_SHARE * estimated) {
        return Err(RobotError::GraspCheck {
            object: estimate.name.clone(),
            width_m,
            estimated_m: estimated,
        });
    }
    let offset_m = (faces[0] - faces[1]) / 2.0;
    let mut checked = grasp.clone();
    checked.gripper_from_object.translation.vector.y = offset_m;
    Ok(GraspCheck {
        width_m,
        offset_m,
        grasp: checked,
    })
}

/// A pour: the cup upright above the bowl, then tilted about its lip, which stays over the
/// bowl and sinks towards the rim as the cup turns (the cup's body rises out of the way).
#[derive(Clone, Debug, PartialEq)]
pub struct PourPlan {
    /// Gripper pose with the cup upright, its lip over the bowl.
    pub above: Isometry3<f64>,
    /// Gripper pose with the cup tilted by the full pour angle.
    pub tilted: Isometry3<f64>,
    /// Horizontal unit axis of the tilt, world frame.
    pub tilt_axis: Vector3<f64>,
    /// The full pour angle, rad.
    pub tilt_rad: f64,
    /// The lip's position with the cup upright, world frame.
    lip: Point3<f64>,
    /// How far the lip sinks as the cup turns from upright to horizontal, m.
    lip_drop_m: f64,
    /// The lip in the cup's frame.
    lip_in_object: Vector3<f64>,
    /// The cup's orientation, upright.
    upright: UnitQuaternion<f64>,
    object_from_gripper: Isometry3<f64>,
}

impl PourPlan {
    /// The gripper pose with the cup tilted by `tilt_rad` (0 is upright).
    pub fn gripper_at(&self, tilt_rad: f64) -> Isometry3<f64> {
        let axis = Unit::new_normalize(self.tilt_axis);
        let rotation = UnitQuaternion::from_axis_angle(&axis, tilt_rad) * self.upright;
        let lip = self.lip - Vector3::z() * self.lip_drop_m * (1.0 - tilt_rad.cos().max(0.0));
        let world_from_object = Isometry3::from_parts(
            Translation3::from(lip.coords - rotation * self.lip_in_object),
            rotation,
        );
        world_from_object * self.object_from_gripper
    }

    /// The tilt from `from_rad` to `to_rad` on a trapezoidal angle profile within the angular
    /// limits of `limits`.
    pub fn tilt(&self, from_rad: f64, to_rad: f64, limits: &crate::motion::MoveLimits) -> PourTilt {
        let (speed, accel) = (
            limits.max_angular_speed_rad_s.max(1e-6),
            limits.max_angular_accel_rad_s2.max(1e-6),
        );
        PourTilt {
            plan: self.clone(),
            from_rad,
            to_rad,
            duration_secs: crate::motion::trapezoid_duration(
                (to_rad - from_rad).abs(),
                speed,
                accel,
            ),
            ramp_secs: speed / accel,
        }
    }
}

/// The tilting part of a [`PourPlan`] as a [`Motion`](crate::motion::Motion).
#[derive(Clone, Debug)]
pub struct PourTilt {
    plan: PourPlan,
    from_rad: f64,
    to_rad: f64,
    duration_secs: f64,
    ramp_secs: f64,
}

impl crate::motion::Motion for PourTilt {
    fn duration_secs(&self) -> f64 {
        self.duration_secs
    }

    fn pose_at(&self, t_secs: f64) -> Isometry3<f64> {
        let s = crate::motion::trapezoid_fraction(t_secs, self.duration_secs, self.ramp_secs);
        self.plan
            .gripper_at(self.from_rad + (self.to_rad - self.from_rad) * s)
    }
}

/// Share of the bowl's radius by which the lip stops short of the bowl's centre: the water
/// leaves the lip moving outwards (in simulation, 0.2 spilled half of it over the far rim of
/// a 10.5 cm bowl).
const POUR_LEAD: f64 = 0.5;

/// Pours from the cup held as in `grasp` into `bowl`. The cup comes upright with its lip (the
/// rim point facing the bowl) over the bowl, half-way between its centre and its rim, and its bottom
/// `clearance_m` above the bowl's rim; it then turns by `tilt_rad` about the lip, which sinks
/// as the cup turns until it is `clearance_m` above the rim once the cup is horizontal.
///
/// The cup rolls about the grasp's approach: the lip faces across the approach, on the side
/// nearer the line from `cup_from` (where the cup comes from) to the bowl, and the tilt axis
/// is horizontal and along the approach. So the hand turns in place and never swings under
/// the cup: tilted towards a hand on the bowl's side, the hand would sink the cup's radius
/// plus its own reach below the lip and strike the bowl (seen in simulation, where the bowl
/// stood between the cup and the robot).
pub fn plan_pour(
    grasp: &GraspPlan,
    cup_size_m: [f64; 3],
    cup_from: &Point3<f64>,
    bowl: &ObjectEstimate,
    clearance_m: f64,
    tilt_rad: f64,
) -> PourPlan {
    let object_from_gripper = grasp.gripper_from_object.inverse();
    let bowl_centre = bowl.centre();
    let bowl_top = bowl_centre.z + bowl.size_m[2] / 2.0;
    let to_bowl = Vector3::new(bowl_centre.x - cup_from.x, bowl_centre.y - cup_from.y, 0.0);
    let across = Vector3::z().cross(&grasp.approach);
    let towards = match Vector3::new(across.x, across.y, 0.0).try_normalize(1e-9) {
        Some(across) if across.dot(&to_bowl) < 0.0 => -across,
        Some(across) => across,
        None => to_bowl.try_normalize(1e-9).unwrap_or_else(Vector3::x),
    };
    let tilt_axis = Vector3::z().cross(&towards);
    let (radius, height) = (0.5 * cup_size_m[0].max(cup_size_m[1]), cup_size_m[2]);
    let upright = upright_at(grasp, &Point3::origin()).rotation;
    let lip_in_object = upright.inverse() * (towards * radius) + Vector3::z() * (height / 2.0);
    let lead = POUR_LEAD * bowl.radius();
    let lip = Point3::new(
        bowl_centre.x - towards.x * lead,
        bowl_centre.y - towards.y * lead,
        bowl_top + clearance_m + height,
    );
    let mut plan = PourPlan {
        above: Isometry3::identity(),
        tilted: Isometry3::identity(),
        tilt_axis,
        tilt_rad,
        lip,
        lip_drop_m: height,
        lip_in_object,
        upright,
        object_from_gripper,
    };
    plan.above = plan.gripper_at(0.0);
    plan.tilted = plan.gripper_at(tilt_rad);
    plan
}

#[cfg(test)]
mod tests;
