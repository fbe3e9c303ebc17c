use super::*;
use crate::render::{Bvh, Ray};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded soup of small triangles in a 2 m cube around `centre`.
fn soup(rng: &mut ChaCha8Rng, centre: Vec3, count: usize) -> Vec<[Vec3; 3]> {
    let mut point = |s: f32| {
        Vec3::new(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        )
    };
    (0..count)
        .map(|_| {
            let c = centre + point(1.0);
            [c + point(0.15), c + point(0.15), c + point(0.15)]
        })
        .collect()
}

/// Every pixel's binned closest hit is the BVH's closest hit along the same ray, and
/// the opaque-only depth is the BVH's filtered hit.
#[test]
fn camera_hits_agree_with_the_bvh() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let world_from_camera = Isometry3::new(
        nalgebra::Vector3::new(0.3, -0.2, 0.1),
        nalgebra::Vector3::new(0.2, -0.1, 0.3),
    );
    // Triangles 1.5–4.5 m in front of the camera, and some behind it and across it.
    let ahead = world_from_camera * Point3::new(0.0, 0.0, 3.0);
    let mut triangles = soup(
        &mut rng,
        Vec3::new(ahead.x as f32, ahead.y as f32, ahead.z as f32),
        600,
    );
    let at = world_from_camera * Point3::new(0.0, 0.0, 0.0);
    triangles.extend(soup(
        &mut rng,
        Vec3::new(at.x as f32, at.y as f32, at.z as f32),
        100,
    ));
    let opaque = |t: u32| !t.is_multiple_of(3);
    let camera = CameraSpec {
        width_px: 96,
        height_px: 72,
        fx: 80.0,
        fy: 80.0,
        cx: 47.3,
        cy: 36.1,
    };
    let mut hits = CameraHits::default();
    camera_hits(
        &triangles,
        opaque,
        &camera,
        &world_from_camera,
        &mut CameraScratch::default(),
        &mut hits,
    );
    let bvh = Bvh::build(&triangles);
    let (mut hit_pixels, mut differing) = (0, 0);
    for v in 0..72 {
        for u in 0..96 {
            let k = v * 96 + u;
            let d_cam = camera
                .unproject([u as f64 + 0.5, v as f64 + 0.5], 1.0)
                .coords;
            let d = world_from_camera.rotation * d_cam.normalize();
            let o = world_from_camera.translation.vector;
            let ray = Ray {
                origin: Vec3::new(o.x as f32, o.y as f32, o.z as f32),
                direction: Vec3::new(d.x as f32, d.y as f32, d.z as f32),
            };
            let scale = d_cam.norm() as f32;
            let want = bvh.cast(&ray, CAMERA_NEAR_M, f32::MAX);
            let want_opaque = bvh.cast_filtered(&ray, CAMERA_NEAR_M, f32::MAX, opaque);
            let got = (hits.triangle[k] != u32::MAX).then(|| (hits.triangle[k], hits.depth[k]));
            hit_pixels += usize::from(want.is_some());
            let same = match (got, want) {
                (None, None) => true,
                (Some((tri, z)), Some(hit)) => {
                    tri == hit.triangle && (z * scale - hit.t).abs() < 1e-4
                }
                _ => false,
            };
            let same_opaque = match want_opaque {
                None => hits.opaque_depth[k].is_infinite(),
                Some(hit) => (hits.opaque_depth[k] * scale - hit.t).abs() < 1e-4,
            };
            differing += usize::from(!same || !same_opaque);
        }
    }
    assert!(hit_pixels > 2000, "only {hit_pixels} pixels hit");
    // Rounding differs between the two tests only for rays through a shared edge or
    // vertex; random soups have next to none.
    assert!(differing <= 3, "{differing} of 6912 pixels differ");
}

/// The binned shadow rays find the same blockers and glass crossings as the BVH's
/// any-hit traversal, for points all around the light.
#[test]
fn light_visibility_agrees_with_the_bvh() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let light = Vec3::new(0.1, 0.2, 0.3);
    let triangles = soup(&mut rng, light, 800);
    let glass = |t: u32| t.is_multiple_of(2);
    let points: Vec<Vec3> = (0..4000)
        .map(|_| {
            light
                + Vec3::new(
                    rng.random_range(-1.5..1.5),
                    rng.random_range(-1.5..1.5),
                    rng.random_range(-1.5..1.5),
                )
        })
        .collect();
    let mut visibility = Vec::new();
    light_visibility(
        &triangles,
        glass,
        light,
        &points,
        0.5,
        1e-4,
        &mut LightScratch::default(),
        &mut visibility,
    );
    let bvh = Bvh::build(&triangles);
    let (mut differing, mut shadowed, mut through_glass) = (0, 0, 0);
    for (p, &got) in points.iter().zip(&visibility) {
        let to_light = light - *p;
        let distance = to_light.length();
        let ray = Ray {
            origin: *p,
            direction: to_light / distance,
        };
        let mut crossed = 0;
        let blocked = bvh.any_hit(&ray, 1e-4, distance, |t, _| {
            crossed += 1;
            !glass(t)
        });
        let want = if blocked { 0.0 } else { 0.5f32.powi(crossed) };
        shadowed += usize::from(blocked);
        through_glass += usize::from(!blocked && crossed > 0);
        differing += usize::from((got - want).abs() > 1e-6);
    }
    assert!(
        shadowed > 400 && through_glass > 400,
        "{shadowed} shadowed, {through_glass} through glass"
    );
    assert!(differing <= 4, "{differing} of 4000 points differ");
}
