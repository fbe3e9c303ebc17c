//! Small inline fixtures shared by the unit tests of several layers: a patch, an image with
//! rectangular objects, a line of points.

use crate::data::dataset::{CATEGORY_NAMES, ImageMeta, ObjectAnnotation, Pose, RgbdImage};
use crate::data::patch::{Patch, PatchBox};
use crate::data::point_cloud::{GeneralizedPointCloud, POINT_CHANNELS};

const K: [[f64; 3]; 3] = [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]];

/// An `s × s` patch: the object covers the left half, the sensor sees 0.8 m around it and
/// nothing on it.
pub(crate) fn patch(s: usize) -> Patch {
    let plane = s * s;
    let patch_box = PatchBox {
        u0: 300.0,
        v0: 220.0,
        side: 40.0,
    };
    let ray = patch_box.ray_planes(&K, s);
    let inside = |p: usize| p % s < s / 2;
    Patch {
        size: s,
        patch_box,
        object_id: 1,
        rgb: vec![0.5; 3 * plane],
        depth_raw: (0..plane)
            .map(|p| if inside(p) { 0.0 } else { 0.8 })
            .collect(),
        ray,
        mask: (0..plane).map(|p| f32::from(inside(p))).collect(),
        depth_gt: vec![0.75; plane],
        normal: vec![0.0; 3 * plane],
        silhouette: Default::default(),
    }
}

/// A `width × height` px image of a grey table at 1 m with `objects`: `(id, category
/// index, [x0, y0, x1, y1) px)`, glass giving no depth.
pub(crate) fn image_with(
    width: usize,
    height: usize,
    objects: &[(u8, usize, [usize; 4])],
) -> RgbdImage {
    let n = width * height;
    let mut image = RgbdImage {
        meta: ImageMeta {
            index: 0,
            seed: 0,
            width: width as u32,
            height: height as u32,
            k: [[500.0, 0.0, 0.0], [0.0, 500.0, 0.0], [0.0, 0.0, 1.0]],
            world_from_camera: Pose::IDENTITY,
            objects: Vec::new(),
        },
        rgb: (0..n).map(|p| [100 + (p % 7) as u8 * 10, 90, 80]).collect(),
        depth_raw: vec![1.0; n],
        depth_gt: vec![1.0; n],
        normal: vec![[0.0, 0.0, -1.0]; n],
        instance: vec![0; n],
        category: vec![0; n],
    };
    for &(id, category, [x0, y0, x1, y1]) in objects {
        for y in y0..y1 {
            for x in x0..x1 {
                let p = y * width + x;
                image.instance[p] = id;
                image.category[p] = category as u8 + 1;
                image.depth_raw[p] = 0.0;
                image.rgb[p] = [200, 210, 220];
            }
        }
        image.meta.objects.push(ObjectAnnotation {
            id,
            instance: format!("object-{id}"),
            category: CATEGORY_NAMES[category].to_owned(),
            scale: [0.08, 0.08, 0.1],
            camera_from_object: Pose::IDENTITY,
            world_from_object: Pose::IDENTITY,
            bbox: Some([x0 as u32, y0 as u32, x1 as u32 - 1, y1 as u32 - 1]),
            visible_pixels: ((x1 - x0) * (y1 - y0)) as u32,
        });
    }
    image
}

/// `n` points 1 cm apart along the camera's x axis, 1 m away.
pub(crate) fn line_cloud(n: usize) -> GeneralizedPointCloud {
    GeneralizedPointCloud {
        features: vec![0.5; n * POINT_CHANNELS],
        pixels: (0..n).collect(),
        points_m: (0..n).map(|k| [k as f32 * 0.01, 0.0, 1.0]).collect(),
        translation_prior_m: [(n - 1) as f32 * 0.005, 0.0, 1.0],
    }
}
