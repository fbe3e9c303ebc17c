//! Object patches, the input of TransNet's first stage: the image cropped around an object's
//! box and resampled to a fixed `S × S`, with the ray direction of every patch pixel (the
//! paper's equation 1).
//!
//! The crop is a square around the box (side [`PATCH_MARGIN`] × its longer side), so objects
//! keep their aspect ratio; parts outside the image read as zero. Pixels are resampled by
//! nearest neighbour: depth and masks must not blend valid with invalid values. The ray
//! direction is computed at each patch pixel's exact position in the image.
//!
//! [`PATCH_SIZE`] is 32, chosen for the CPU: at 32 × 32 both stage-1 networks run on one patch
//! in about 10 ms and train at 0.1–0.2 s per batch of 8 on the 2-core development machine; at
//! 64 × 64 they took 4× as long (55 ms per patch, beyond the 15 ms budget). A cup 1 m away
//! (about 60 × 100 px in a 640 × 480 L515 frame) is seen at a third of its resolution, which
//! still leaves some 500 object pixels per patch for the generalized point cloud.

use crate::core::camera::normalised;
use crate::core::error::PerceptionError;
use crate::data::dataset::RgbdImage;
use crate::data::silhouette::Silhouette;

/// Default patch side, px.
pub const PATCH_SIZE: usize = 32;

/// Side of the square crop relative to the longer side of the object's box.
pub const PATCH_MARGIN: f64 = 1.15;

/// A square crop of the image, in pixel coordinates (continuous: pixel `(u, v)` covers
/// `[u, u + 1) × [v, v + 1)`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PatchBox {
    /// Left edge, px.
    pub u0: f64,
    /// Top edge, px.
    pub v0: f64,
    /// Side, px.
    pub side: f64,
}

impl PatchBox {
    /// The square of side `margin` × the longer side of `bbox` (`[u_min, v_min, u_max,
    /// v_max]`, inclusive), centred on it.
    pub fn around(bbox: [u32; 4], margin: f64) -> Self {
        let [u_min, v_min, u_max, v_max] = bbox.map(f64::from);
        let (w, h) = (u_max - u_min + 1.0, v_max - v_min + 1.0);
        let side = w.max(h) * margin.max(1.0);
        let (cu, cv) = ((u_min + u_max + 1.0) / 2.0, (v_min + v_max + 1.0) / 2.0);
        Self {
            u0: cu - side / 2.0,
            v0: cv - side / 2.0,
            side,
        }
    }

    /// The image position of the centre of patch pixel `(i, j)` (row, column) of an
    /// `size × size` patch.
    pub fn image_position(&self, size: usize, i: usize, j: usize) -> (f64, f64) {
        let step = self.side / size as f64;
        (
            self.u0 + (j as f64 + 0.5) * step,
            self.v0 + (i as f64 + 0.5) * step,
        )
    }

    /// The ray direction (equation 1) at every pixel centre of a `size × size` patch from
    /// this box, 3 channel-major planes.
    pub fn ray_planes(&self, k: &[[f64; 3]; 3], size: usize) -> Vec<f32> {
        let plane = size * size;
        let mut rays = vec![0.0; 3 * plane];
        for i in 0..size {
            for j in 0..size {
                let (u, v) = self.image_position(size, i, j);
                for (c, r) in ray_direction(k, u, v).iter().enumerate() {
                    rays[c * plane + i * size + j] = *r as f32;
                }
            }
        }
        rays
    }
}

/// The ray direction of the paper's equation (1) at image position `(u, v)`:
/// `K⁻¹ p / ‖K⁻¹ p‖²` with `p = [u, v, 1]ᵀ`, in the camera frame.
pub fn ray_direction(k: &[[f64; 3]; 3], u: f64, v: f64) -> [f64; 3] {
    let [x, y] = normalised(k, u, v);
    let norm2 = x * x + y * y + 1.0;
    [x / norm2, y / norm2, 1.0 / norm2]
}

/// An object's patch: channel-major `S × S` planes.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// Side `S`, px.
    pub size: usize,
    /// Where it was cut from.
    pub patch_box: PatchBox,
    /// Object id of the mask.
    pub object_id: u8,
    /// RGB in `[0, 1]`, 3 planes.
    pub rgb: Vec<f32>,
    /// Sensor depth, m (0 = no return), 1 plane.
    pub depth_raw: Vec<f32>,
    /// Ray direction (equation 1), 3 planes.
    pub ray: Vec<f32>,
    /// 1 on the object's pixels, else 0, 1 plane.
    pub mask: Vec<f32>,
    /// True depth, m, 1 plane.
    pub depth_gt: Vec<f32>,
    /// True normal in the camera frame, 3 planes.
    pub normal: Vec<f32>,
    /// The object's outline at the image's full resolution, within the patch's box.
    pub silhouette: Silhouette,
}

impl Patch {
    /// Cuts the patch of object `object_id` of `image` from `patch_box`, resampled to
    /// `size × size`. Fails on a size of 0, a box that is not finite and positive, and an
    /// object none of whose pixels fall in the patch (an empty mask).
    pub fn extract(
        image: &RgbdImage,
        object_id: u8,
        patch_box: PatchBox,
        size: usize,
    ) -> Result<Self, PerceptionError> {
        if size == 0 {
            return Err(PerceptionError::Invalid("patch size 0".into()));
        }
        let finite = [patch_box.u0, patch_box.v0, patch_box.side]
            .iter()
            .all(|x| x.is_finite());
        if !finite || patch_box.side <= 0.0 {
            return Err(PerceptionError::Invalid(format!(
                "patch box {patch_box:?} is not a finite, positive square"
            )));
        }
        let (w, h) = (image.meta.width as usize, image.meta.height as usize);
        let plane = size * size;
        let mut patch = Self {
            size,
            patch_box,
            object_id,
            rgb: vec![0.0; 3 * plane],
            depth_raw: vec![0.0; plane],
            ray: patch_box.ray_planes(&image.meta.k, size),
            mask: vec![0.0; plane],
            depth_gt: vec![0.0; plane],
            normal: vec![0.0; 3 * plane],
            silhouette: Silhouette::default(),
        };
        let mut inside = 0;
        for i in 0..size {
            for j in 0..size {
                let p = i * size + j;
                let (u, v) = patch_box.image_position(size, i, j);
                let (pu, pv) = (u.floor(), v.floor());
                if pu < 0.0 || pv < 0.0 || pu >= w as f64 || pv >= h as f64 {
                    continue;
                }
                let q = pv as usize * w + pu as usize;
                for c in 0..3 {
                    patch.rgb[c * plane + p] = image.rgb[q][c] as f32 / 255.0;
                    patch.normal[c * plane + p] = image.normal[q][c];
                }
                patch.depth_raw[p] = image.depth_raw[q];
                patch.depth_gt[p] = image.depth_gt[q];
                if image.instance[q] == object_id {
                    patch.mask[p] = 1.0;
                    inside += 1;
                }
            }
        }
        if inside == 0 {
            return Err(PerceptionError::Invalid(format!(
                "object {object_id}: empty mask in the patch {patch_box:?}"
            )));
        }
        let lo = |x: f64| x.floor().max(0.0) as usize;
        let hi = |x: f64| x.ceil().max(0.0) as usize;
        let region = [
            lo(patch_box.u0),
            lo(patch_box.v0),
            hi(patch_box.u0 + patch_box.side),
            hi(patch_box.v0 + patch_box.side),
        ];
        patch.silhouette =
            Silhouette::of_mask(&image.instance, w, object_id, region, &image.meta.k);
        Ok(patch)
    }

    /// The patch of annotated object `object_id` around its ground-truth box, at `size`.
    pub fn of_object(
        image: &RgbdImage,
        object_id: u8,
        size: usize,
    ) -> Result<Self, PerceptionError> {
        let bbox = image
            .meta
            .objects
            .iter()
            .find(|o| o.id == object_id)
            .and_then(|o| o.bbox)
            .ok_or_else(|| {
                PerceptionError::Invalid(format!(
                    "image {}: object {object_id} is not visible",
                    image.meta.index
                ))
            })?;
        Self::extract(image, object_id, PatchBox::around(bbox, PATCH_MARGIN), size)
    }

    /// Pixels of the object in the patch.
    pub fn mask_pixels(&self) -> usize {
        self.mask.iter().filter(|&&m| m > 0.5).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::dataset::{ImageMeta, ObjectAnnotation, Pose};

    const K: [[f64; 3]; 3] = [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]];

    #[test]
    fn ray_direction_follows_equation_one() {
        // At the principal point the ray is the optical axis, of length 1.
        assert_eq!(ray_direction(&K, 320.0, 240.0), [0.0, 0.0, 1.0]);
        // 600 px right of it: K⁻¹p = (1, 0, 1), ‖·‖² = 2.
        let r = ray_direction(&K, 920.0, 240.0);
        assert!((r[0] - 0.5).abs() < 1e-12 && r[1].abs() < 1e-12 && (r[2] - 0.5).abs() < 1e-12);
        // 300 px down: (0, 0.5, 1) / 1.25.
        let r = ray_direction(&K, 320.0, 540.0);
        assert!((r[1] - 0.4).abs() < 1e-12 && (r[2] - 0.8).abs() < 1e-12);
    }

    fn image(w: u32, h: u32) -> RgbdImage {
        let n = (w * h) as usize;
        // Object 1 covers columns 2..=5 of rows 1..=2.
        let inside = |k: usize| {
            let (u, v) = (k % w as usize, k / w as usize);
            (2..=5).contains(&u) && (1..=2).contains(&v)
        };
        RgbdImage {
            meta: ImageMeta {
                index: 0,
                seed: 0,
                width: w,
                height: h,
                k: K,
                world_from_camera: Pose::IDENTITY,
                objects: vec![ObjectAnnotation {
                    id: 1,
                    instance: "water_cup_10".into(),
                    category: "water_cup".into(),
                    scale: [0.06, 0.06, 0.12],
                    camera_from_object: Pose {
                        position: [0.0, 0.0, 1.0],
                        ..Pose::IDENTITY
                    },
                    world_from_object: Pose::IDENTITY,
                    bbox: Some([2, 1, 5, 2]),
                    visible_pixels: 8,
                }],
            },
            rgb: (0..n).map(|k| [k as u8, 0, 255]).collect(),
            depth_raw: (0..n).map(|k| k as f32 * 0.01).collect(),
            depth_gt: (0..n).map(|k| 1.0 + k as f32 * 0.01).collect(),
            normal: vec![[0.0, 0.0, -1.0]; n],
            instance: (0..n).map(|k| inside(k) as u8).collect(),
            category: (0..n).map(|k| 2 * inside(k) as u8).collect(),
        }
    }

    #[test]
    fn the_crop_is_a_square_around_the_box() -> Result<(), PerceptionError> {
        let img = image(8, 6);
        let b = PatchBox::around([2, 1, 5, 2], 1.0);
        // The box is 4 × 2 px centred on (4, 2): a 4 px square from (2, 0).
        assert_eq!(
            b,
            PatchBox {
                u0: 2.0,
                v0: 0.0,
                side: 4.0
            }
        );
        let patch = Patch::extract(&img, 1, b, 4)?;
        // One patch pixel per image pixel: row i of the patch is image row i, columns 2..6.
        for i in 0..4 {
            for j in 0..4 {
                let q = i * 8 + j + 2;
                assert_eq!(patch.depth_raw[i * 4 + j], img.depth_raw[q]);
                assert_eq!(patch.mask[i * 4 + j], img.instance[q] as f32);
                assert_eq!(patch.rgb[i * 4 + j], q as f32 / 255.0);
                assert_eq!(patch.rgb[2 * 16 + i * 4 + j], 1.0);
            }
        }
        assert_eq!(patch.mask_pixels(), 8);
        // Ray directions at the patch pixel centres.
        let r = ray_direction(&K, 2.5, 0.5);
        assert_eq!(patch.ray[0], r[0] as f32);
        assert_eq!(patch.ray[32], r[2] as f32);
        Ok(())
    }

    #[test]
    fn outside_the_image_reads_zero_and_bad_inputs_are_errors() -> Result<(), PerceptionError> {
        let img = image(8, 6);
        let patch = Patch::extract(
            &img,
            1,
            PatchBox {
                u0: -4.0,
                v0: -2.0,
                side: 8.0,
            },
            8,
        )?;
        assert_eq!(patch.depth_gt[0], 0.0);
        assert!(patch.depth_gt.iter().all(|d| d.is_finite()));
        // An empty mask, a size of 0, a NaN box, an invisible object.
        let empty = Patch::extract(&img, 2, PatchBox::around([2, 1, 5, 2], 1.2), 8);
        assert!(matches!(empty, Err(PerceptionError::Invalid(m)) if m.contains("empty mask")));
        assert!(Patch::extract(&img, 1, PatchBox::around([2, 1, 5, 2], 1.2), 0).is_err());
        let nan = PatchBox {
            u0: f64::NAN,
            v0: 0.0,
            side: 4.0,
        };
        assert!(Patch::extract(&img, 1, nan, 4).is_err());
        assert!(Patch::of_object(&img, 3, 8).is_err());
        Ok(())
    }
}
