//! Geometry of TransNet's pose decoders and of the pose metrics:
//! - [`orthogonalise`]: the x- and z-axis estimates, each with a confidence, turned
//!   perpendicular by rotating both in their common plane, the less confident one further;
//! - [`rotation_error_deg`]: the rotation error, about the z axis only for the axis-symmetric
//!   categories (bowl, water_cup and wine_cup are all symmetric about their z);
//! - [`iou_3d`]: the exact volume IoU of two oriented boxes, by clipping one convex box with
//!   the other's six planes; [`iou_3d_symmetric`] first turns the estimate about its symmetry
//!   axis to face the truth, as the NOCS evaluation does for symmetric objects.

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};

/// An oriented box: its pose (`world_from_box`) and full side lengths, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// Pose of the box's centre and axes.
    pub world_from_box: Isometry3<f64>,
    /// Side lengths along the box's x, y, z, m.
    pub size_m: Vector3<f64>,
}

/// The rigid transform of a row-major 4×4 matrix; fails unless it is finite, its rotation
/// part orthonormal within 1e-6 with determinant +1, and its last row `[0, 0, 0, 1]`.
pub fn rigid_transform(m: &[[f64; 4]; 4]) -> Result<Isometry3<f64>, String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("not finite".into());
    }
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6
        || r.determinant() < 0.0
        || m[3] != [0.0, 0.0, 0.0, 1.0]
    {
        return Err("not a rigid transform".into());
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[0][3], m[1][3], m[2][3]),
        rotation,
    ))
}

/// Makes the axis estimates `x` and `z` perpendicular, weighted by their confidences: the
/// correction `θ − 90°` of their angle `θ` is shared between them in the plane they span, axis
/// `x` taking the fraction `c_z / (c_x + c_z)`. Returns the rotation whose columns are the
/// corrected x, `z × x` and z, or `None` for parallel or zero axes or non-positive confidences.
pub fn orthogonalise(
    x: Vector3<f64>,
    confidence_x: f64,
    z: Vector3<f64>,
    confidence_z: f64,
) -> Option<Rotation3<f64>> {
    let (x, z) = (x.try_normalize(1e-12)?, z.try_normalize(1e-12)?);
    if !(confidence_x > 0.0 && confidence_z > 0.0) {
        return None;
    }
    let normal = Unit::try_new(x.cross(&z), 1e-9)?;
    let theta = x.dot(&z).clamp(-1.0, 1.0).acos();
    let excess = theta - std::f64::consts::FRAC_PI_2;
    let share_x = confidence_z / (confidence_x + confidence_z);
    // About `normal = x × z`, a positive angle turns x towards z and z away from x.
    let x = Rotation3::from_axis_angle(&normal, excess * share_x) * x;
    let z = Rotation3::from_axis_angle(&normal, -excess * (1.0 - share_x)) * z;
    let y = z.cross(&x);
    Some(Rotation3::from_basis_unchecked(&[x, y, z]))
}

/// Rotation error between an estimate and the truth, degrees: the angle between their z axes
/// when `symmetric` (the object is the same turned about z), else the full geodesic angle.
pub fn rotation_error_deg(
    estimate: &UnitQuaternion<f64>,
    truth: &UnitQuaternion<f64>,
    symmetric: bool,
) -> f64 {
    if symmetric {
        let (a, b) = (estimate * Vector3::z(), truth * Vector3::z());
        a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees()
    } else {
        estimate.angle_to(truth).to_degrees()
    }
}

/// A convex polyhedron as its faces' vertex loops.
type Polyhedron = Vec<Vec<Point3<f64>>>;

fn box_faces(b: &OrientedBox) -> Polyhedron {
    let h = b.size_m / 2.0;
    let corner =
        |sx: f64, sy: f64, sz: f64| b.world_from_box * Point3::new(sx * h.x, sy * h.y, sz * h.z);
    let face = |axis: usize, side: f64| {
        // The four corners with coordinate `axis` at `side`, in loop order.
        let loop_ = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        loop_
            .iter()
            .map(|&(a, b)| match axis {
                0 => corner(side, a, b),
                1 => corner(a, side, b),
                _ => corner(a, b, side),
            })
            .collect::<Vec<_>>()
    };
    (0..3)
        .flat_map(|axis| [face(axis, -1.0), face(axis, 1.0)])
        .collect()
}

/// Keeps the part of `poly` where `normal · p ≤ offset`.
fn clip(poly: &Polyhedron, normal: &Vector3<f64>, offset: f64) -> Polyhedron {
    let side = |p: &Point3<f64>| normal.dot(&p.coords) - offset;
    // Nothing beyond the plane: unchanged (a face lying on it must not gain a second cap).
    if poly.iter().flatten().all(|p| side(p) <= 0.0) {
        return poly.clone();
    }
    let mut faces = Vec::new();
    let mut cap: Vec<Point3<f64>> = Vec::new();
    for face in poly {
        let mut out = Vec::new();
        for k in 0..face.len() {
            let (a, b) = (face[k], face[(k + 1) % face.len()]);
            let (sa, sb) = (side(&a), side(&b));
            if sa <= 0.0 {
                out.push(a);
            }
            if (sa < 0.0 && sb > 0.0) || (sa > 0.0 && sb < 0.0) {
                let crossing = a + (b - a) * (sa / (sa - sb));
                out.push(crossing);
                cap.push(crossing);
            } else if sa == 0.0 {
                cap.push(a);
            }
        }
        if out.len() >= 3 {
            faces.push(out);
        }
    }
    if cap.len() >= 3 {
        // Order the cap's points by angle about their centroid, in the plane.
        let centre = cap.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / cap.len() as f64;
        let u = (cap[0].coords - centre)
            .try_normalize(1e-15)
            .unwrap_or_else(|| normal.cross(&Vector3::x()).normalize());
        let v = normal.cross(&u);
        cap.sort_by(|p, q| {
            let angle = |p: &Point3<f64>| {
                (p.coords - centre)
                    .dot(&v)
                    .atan2((p.coords - centre).dot(&u))
            };
            angle(p).total_cmp(&angle(q))
        });
        faces.push(cap);
    }
    faces
}

fn volume(poly: &Polyhedron) -> f64 {
    let vertices: Vec<&Point3<f64>> = poly.iter().flatten().collect();
    if vertices.is_empty() {
        return 0.0;
    }
    let o = vertices.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / vertices.len() as f64;
    poly.iter()
        .map(|face| {
            (1..face.len().saturating_sub(1))
                .map(|k| {
                    let (a, b, c) = (
                        face[0].coords - o,
                        face[k].coords - o,
                        face[k + 1].coords - o,
                    );
                    a.dot(&b.cross(&c)).abs() / 6.0
                })
                .sum::<f64>()
        })
        .sum()
}

/// Exact volume IoU of two oriented boxes, in `[0, 1]`.
pub fn iou_3d(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let (va, vb) = (a.size_m.product(), b.size_m.product());
    if !(va > 0.0 && vb > 0.0) {
        return 0.0;
    }
    // Clip b by a's six planes, in the world frame.
    let mut poly = box_faces(b);
    let half = a.size_m / 2.0;
    for axis in 0..3 {
        let dir = a.world_from_box.rotation * Vector3::ith(axis, 1.0);
        let centre = a.world_from_box.translation.vector.dot(&dir);
        poly = clip(&poly, &dir, centre + half[axis]);
        poly = clip(&poly, &(-dir), -(centre - half[axis]));
        if poly.is_empty() {
            return 0.0;
        }
    }
    let inter = volume(&poly);
    (inter / (va + vb - inter)).clamp(0.0, 1.0)
}

/// [`iou_3d`] for objects symmetric about their z axis: the estimate is first turned about its
/// own z so that its x axis faces the truth's as closely as it can.
pub fn iou_3d_symmetric(estimate: &OrientedBox, truth: &OrientedBox) -> f64 {
    let rotation = estimate.world_from_box.rotation;
    let z = rotation * Vector3::z();
    let target = truth.world_from_box.rotation * Vector3::x();
    let in_plane = target - z * z.dot(&target);
    let turned = match in_plane.try_normalize(1e-9) {
        Some(x) => {
            let y = z.cross(&x);
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]))
        }
        None => rotation,
    };
    let aligned = OrientedBox {
        world_from_box: Isometry3::from_parts(estimate.world_from_box.translation, turned),
        size_m: estimate.size_m,
    };
    iou_3d(&aligned, truth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

    fn cube(x: f64, yaw: f64) -> OrientedBox {
        OrientedBox {
            world_from_box: Isometry3::new(Vector3::new(x, 0.0, 0.0), Vector3::z() * yaw),
            size_m: Vector3::new(1.0, 1.0, 1.0),
        }
    }

    #[test]
    fn iou_of_known_boxes() {
        assert!((iou_3d(&cube(0.0, 0.0), &cube(0.0, 0.0)) - 1.0).abs() < 1e-9);
        // Half a side apart: 0.5 / 1.5.
        assert!((iou_3d(&cube(0.0, 0.0), &cube(0.5, 0.0)) - 1.0 / 3.0).abs() < 1e-9);
        // Turned 45°: the overlap is an octagon of area 2(√2 − 1), IoU 1/√2.
        let iou = iou_3d(&cube(0.0, 0.0), &cube(0.0, FRAC_PI_4));
        assert!(
            (iou - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9,
            "{iou}"
        );
        assert_eq!(iou_3d(&cube(0.0, 0.0), &cube(2.0, 0.3)), 0.0);
        // A box inside a bigger one: the volume ratio.
        let big = OrientedBox {
            size_m: Vector3::new(2.0, 2.0, 2.0),
            ..cube(0.0, 0.3)
        };
        assert!((iou_3d(&big, &cube(0.1, 0.0)) - 1.0 / 8.0).abs() < 1e-9);
        // Symmetric objects: a turn about z costs nothing.
        assert!((iou_3d_symmetric(&cube(0.0, FRAC_PI_4), &cube(0.0, 0.0)) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn iou_is_symmetric_for_seeded_random_boxes() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let random_box = |rng: &mut rand_chacha::ChaCha8Rng| OrientedBox {
            world_from_box: Isometry3::new(
                Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3)),
                Vector3::from_fn(|_, _| rng.random_range(-3.0..3.0)),
            ),
            size_m: Vector3::from_fn(|_, _| rng.random_range(0.2..1.0)),
        };
        let mut overlapping = 0;
        for _ in 0..200 {
            let (a, b) = (random_box(&mut rng), random_box(&mut rng));
            let (ab, ba) = (iou_3d(&a, &b), iou_3d(&b, &a));
            assert!((ab - ba).abs() < 1e-9, "{ab} vs {ba}");
            assert!((0.0..=1.0).contains(&ab));
            overlapping += usize::from(ab > 0.0);
        }
        assert!(overlapping > 100);
    }

    #[test]
    fn orthogonalise_shares_the_correction_by_confidence() -> Result<(), String> {
        // x and z 80° apart in the xz plane; z three times as confident: x turns 7.5° away
        // from z, z 2.5° away from x.
        let x = Vector3::x();
        let z = Vector3::new(80f64.to_radians().cos(), 0.0, 80f64.to_radians().sin());
        let r = orthogonalise(x, 1.0, z, 3.0).ok_or("parallel")?;
        let (rx, rz) = (r * Vector3::x(), r * Vector3::z());
        assert!(rx.dot(&rz).abs() < 1e-12);
        let moved = |a: Vector3<f64>, b: Vector3<f64>| a.angle(&b).to_degrees();
        assert!((moved(rx, x) - 7.5).abs() < 1e-9, "{}", moved(rx, x));
        assert!((moved(rz, z) - 2.5).abs() < 1e-9, "{}", moved(rz, z));
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        // Already perpendicular: unchanged.
        let r = orthogonalise(x, 0.2, Vector3::z(), 0.9).ok_or("parallel")?;
        assert!((r * Vector3::x() - x).norm() < 1e-12);
        assert!(orthogonalise(x, 1.0, x * 2.0, 1.0).is_none());
        assert!(orthogonalise(x, 0.0, Vector3::z(), 1.0).is_none());
        Ok(())
    }

    #[test]
    fn symmetric_rotation_error_ignores_the_turn_about_z() {
        let truth = UnitQuaternion::identity();
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0);
        assert!(rotation_error_deg(&turned, &truth, true).abs() < 1e-9);
        assert!((rotation_error_deg(&turned, &truth, false) - 1f64.to_degrees()).abs() < 1e-9);
        let tipped = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2);
        assert!((rotation_error_deg(&tipped, &truth, true) - 90.0).abs() < 1e-9);
    }
}
