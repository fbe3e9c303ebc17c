//! The `d415` active stereo sensor, simulated from its cause: an IR projector paints a dot
//! pattern on the scene, two IR imagers see it (ray-traced, with refraction and Fresnel
//! reflection at glass), and a semi-global matcher turns the pair into depth.
//!
//! Glass then fails the way it does on a real sensor, and for the same reasons: the pattern
//! seen through a wall is moved differently in each view, the pattern's highlights on the
//! glass move with the viewpoint, and where the two views disagree the uniqueness and
//! left–right checks reject the match (a hole) or it locks onto the pattern on the surface
//! behind (a see-through reading). The holes follow the glass's shape.
//!
//! A frame: the visible pass as for every profile, then an IR pass from each imager under
//! the projector alone, imager noise, [`StereoMatcher`], disparity to depth, and the depth
//! registered into the colour camera (each left pixel's footprint splatted with a z-test).

mod matcher;
mod params;

pub use matcher::{MatcherParams, StereoMatcher};
pub use params::StereoParams;

use nalgebra::{Isometry3, Translation3};
use rapier3d::math::Vector as Vec3;
use rayon::prelude::*;

use super::camera::{CameraSpec, DepthProfile};
use super::frame::{Frame, Pass, Scratch, render_with};
use super::scene::RenderScene;
use super::sensor::PixelRng;
use super::{Illumination, fit, floor, hash2};

/// What a stereo frame adds to [`Frame`]: both IR images, the disparity, and depth in the
/// left imager before registration.
#[derive(Clone, Debug)]
pub struct StereoImages {
    /// The IR imagers' camera (both share it).
    pub camera: CameraSpec,
    /// The left imager (the depth origin) in the colour camera's optical frame.
    pub color_from_left: Isometry3<f64>,
    /// Left-to-right imager distance, m.
    pub baseline_m: f64,
    /// Left IR image, 8-bit linear, row-major.
    pub left: Vec<u8>,
    /// Right IR image.
    pub right: Vec<u8>,
    /// Disparity of each left pixel, px; 0 where unmatched.
    pub disparity: Vec<f32>,
    /// Depth of each left pixel from its disparity, m; 0 where none.
    pub depth_left: Vec<f32>,
}

/// The stereo sensor's buffers, kept between frames, and the projector's pattern.
#[derive(Default)]
pub(in crate::render) struct StereoScratch {
    ir_frame: Option<Frame>,
    matcher: StereoMatcher,
    pattern: Option<Pattern>,
    /// The registration's images of all row bands but the first.
    bands: Vec<Vec<f32>>,
}

/// Texels of the pattern image per pattern pixel, along each axis.
const PATTERN_OVERSAMPLING: f32 = 2.0;

/// The projector's dot pattern as an image over its field of view, sampled bilinearly: a
/// device's fixed pattern, built once for a set of parameters.
struct Pattern {
    /// What it was built from: spacing, sigma, flood, seed, focal length and image size.
    key: [u64; 6],
    /// Half its extent, pattern px, x and y.
    half: [f32; 2],
    width: usize,
    height: usize,
    texels: Vec<f32>,
}

impl Pattern {
    fn key(params: &StereoParams) -> [u64; 6] {
        [
            params.dot_spacing_px.to_bits(),
            params.dot_sigma_px.to_bits(),
            params.flood.to_bits(),
            params.pattern_seed,
            params.ir_focal_px.to_bits(),
            ((params.ir_width_px as u64) << 32) | params.ir_height_px as u64,
        ]
    }

    /// The pattern: the flood plus Gaussian dots. A dot lies in a grid cell with probability
    /// [`DOT_PRESENCE`], at a seeded place in it: cells left empty at random break the
    /// grid's period, which would otherwise repeat the pattern along the rows and make the
    /// matches ambiguous. It covers a little more than the imagers' view.
    fn new(params: &StereoParams) -> Self {
        let margin = 1.1;
        let half = [
            margin * params.ir_width_px as f32 / 2.0,
            margin * params.ir_height_px as f32 / 2.0,
        ];
        let (width, height) = (
            (2.0 * half[0] * PATTERN_OVERSAMPLING) as usize + 2,
            (2.0 * half[1] * PATTERN_OVERSAMPLING) as usize + 2,
        );
        let spacing = params.dot_spacing_px as f32;
        let sigma = params.dot_sigma_px as f32;
        let inv_two_sigma2 = 1.0 / (2.0 * sigma * sigma);
        let reach2 = (3.0 * sigma) * (3.0 * sigma);
        let seed = params.pattern_seed as i64;
        let flood = params.flood as f32;
        let mut texels = vec![0.0f32; width * height];
        texels
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(ty, row)| {
                let v = ty as f32 / PATTERN_OVERSAMPLING - half[1];
                for (tx, texel) in row.iter_mut().enumerate() {
                    let u = tx as f32 / PATTERN_OVERSAMPLING - half[0];
                    let (cu, cv) = (floor(u / spacing) as i64, floor(v / spacing) as i64);
                    let mut sum = flood;
                    for (i, j) in (-1..=1).flat_map(|du| (-1..=1).map(move |dv| (cu + du, cv + dv)))
                    {
                        if hash2(j.wrapping_add(seed), i.wrapping_sub(0x0d07)) >= DOT_PRESENCE {
                            continue;
                        }
                        let jx = hash2(i.wrapping_add(seed), j);
                        let jy = hash2(i, j.wrapping_sub(seed).wrapping_add(0x5eed));
                        let dx = (i as f32 + jx) * spacing - u;
                        let dy = (j as f32 + jy) * spacing - v;
                        let r2 = dx * dx + dy * dy;
                        if r2 < reach2 {
                            sum += (-r2 * inv_two_sigma2).exp();
                        }
                    }
                    *texel = sum;
                }
            });
        Self {
            key: Self::key(params),
            half,
            width,
            height,
            texels,
        }
    }

    /// The pattern at `(u, v)` pattern px from its centre, bilinearly; 0 outside it.
    fn sample(&self, u: f32, v: f32) -> f32 {
        let (x, y) = (
            (u + self.half[0]) * PATTERN_OVERSAMPLING,
            (v + self.half[1]) * PATTERN_OVERSAMPLING,
        );
        if !(x >= 0.0 && y >= 0.0) {
            return 0.0;
        }
        let (ix, iy) = (x as usize, y as usize);
        if ix + 1 >= self.width || iy + 1 >= self.height {
            return 0.0;
        }
        let (fx, fy) = (x - ix as f32, y - iy as f32);
        let at = |i: usize, j: usize| self.texels[j * self.width + i];
        let top = at(ix, iy) + (at(ix + 1, iy) - at(ix, iy)) * fx;
        let bottom = at(ix, iy + 1) + (at(ix + 1, iy + 1) - at(ix, iy + 1)) * fx;
        top + (bottom - top) * fy
    }
}

/// The IR projector as the IR pass sees it: a point source with a dot pattern.
pub(in crate::render) struct Projector<'a> {
    pub(in crate::render) position: Vec3,
    /// Ambient IR radiance every surface receives.
    pub(in crate::render) ambient: f32,
    /// The projector's optical axes in the world: x, y, z (forward).
    axes: [Vec3; 3],
    focal: f32,
    power: f32,
    pattern: &'a Pattern,
}

impl<'a> Projector<'a> {
    fn new(
        params: &StereoParams,
        world_from_projector: &Isometry3<f64>,
        pattern: &'a Pattern,
    ) -> Self {
        let o = world_from_projector.translation.vector;
        let r = world_from_projector
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let axis = |c: usize| Vec3::new(r[(0, c)] as f32, r[(1, c)] as f32, r[(2, c)] as f32);
        Self {
            position: Vec3::new(o.x as f32, o.y as f32, o.z as f32),
            ambient: params.ambient as f32,
            axes: [axis(0), axis(1), axis(2)],
            focal: params.ir_focal_px as f32,
            power: params.projector_power as f32,
            pattern,
        }
    }

    /// The projector's irradiance at world point `p` (visibility aside): its pattern along
    /// the direction of `p`, falling off with the squared distance (1 at 1 m).
    pub(in crate::render) fn irradiance(&self, p: Vec3) -> f32 {
        let d = p - self.position;
        let z = d.dot(self.axes[2]);
        if z <= 1e-6 {
            return 0.0;
        }
        let (u, v) = (
            self.focal * d.dot(self.axes[0]) / z,
            self.focal * d.dot(self.axes[1]) / z,
        );
        self.power * self.pattern.sample(u, v) / d.length_squared()
    }
}

/// Share of the pattern's grid cells holding a dot.
const DOT_PRESENCE: f32 = 0.6;

/// A gamma draw of shape `k ≥ 1` and mean 1 (Marsaglia and Tsang's method).
fn gamma_unit_mean(k: f64, rng: &mut PixelRng) -> f64 {
    let d = k - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = rng.gaussian();
        let v = (1.0 + c * x).powi(3);
        if v <= 0.0 {
            continue;
        }
        let u = rng.uniform();
        // Their squeeze first: it accepts most draws without the logarithms, and only draws
        // the full test accepts too (none differed in 1.8 × 10⁸ tries), so the draws are
        // those of the full test alone.
        let x2 = x * x;
        if u < 1.0 - 0.0331 * x2 * x2 || u.ln() < 0.5 * x2 + d - d * v + d * v.ln() {
            return d * v / k;
        }
    }
}

/// Stream of the IR imagers' noise, apart from the visible pass's.
const IR_NOISE_STREAM: u64 = 0x1d41_5000;

/// The 8-bit IR image of linear `radiance`: exposure, speckle, read noise, clamped.
fn expose(radiance: &[Vec3], params: &StereoParams, seed: u64, image: &mut Vec<u8>) {
    fit(image, radiance.len(), 0);
    image
        .par_iter_mut()
        .zip(radiance.par_iter())
        .enumerate()
        .for_each(|(k, (out, r))| {
            let mut rng = PixelRng::new(seed, k as u64);
            let speckle = if params.speckle_shape > 0.0 {
                gamma_unit_mean(params.speckle_shape, &mut rng)
            } else {
                1.0
            };
            let level = params.exposure * r.x as f64 * speckle + params.read_noise * rng.gaussian();
            *out = (level.clamp(0.0, 255.0) + 0.5) as u8;
        });
}

/// Replaces `frame.depth_raw` with the stereo sensor's depth and fills `frame.stereo`:
/// after the visible pass, an IR pass from each imager, matching, and registration.
pub(in crate::render) fn stereo_depth(
    scene: &RenderScene,
    params: &StereoParams,
    seed: u64,
    scratch: &mut Scratch,
    frame: &mut Frame,
) {
    let ir_camera = params.ir_camera();
    let color_from_left = Isometry3::from(Translation3::new(params.left_offset_m, 0.0, 0.0));
    let world_from_left = frame.world_from_camera * color_from_left;
    let world_from_right =
        world_from_left * Isometry3::from(Translation3::new(params.baseline_m, 0.0, 0.0));
    let world_from_projector =
        world_from_left * Isometry3::from(Translation3::new(params.projector_offset_m, 0.0, 0.0));
    let mut own = std::mem::take(&mut scratch.stereo);
    if own
        .pattern
        .as_ref()
        .is_some_and(|p| p.key != Pattern::key(params))
    {
        own.pattern = None;
    }
    let pattern = &*own.pattern.get_or_insert_with(|| Pattern::new(params));
    let projector = Projector::new(params, &world_from_projector, pattern);
    let ir_frame = own
        .ir_frame
        .get_or_insert_with(|| Frame::empty(ir_camera, world_from_left));
    let mut stereo = frame.stereo.take().unwrap_or_else(|| StereoImages {
        camera: ir_camera,
        color_from_left,
        baseline_m: params.baseline_m,
        left: Vec::new(),
        right: Vec::new(),
        disparity: Vec::new(),
        depth_left: Vec::new(),
    });
    stereo.camera = ir_camera;
    stereo.color_from_left = color_from_left;
    stereo.baseline_m = params.baseline_m;
    for (k, world_from_imager) in [world_from_right, world_from_left].iter().enumerate() {
        render_with(
            scene,
            &ir_camera,
            world_from_imager,
            Pass {
                illumination: Illumination::Projector(&projector),
                profile: DepthProfile::Ideal,
                seed,
                radiance_only: true,
            },
            scratch,
            ir_frame,
        );
        frame.rays_cast += ir_frame.rays_cast;
        let image = if k == 0 {
            &mut stereo.right
        } else {
            &mut stereo.left
        };
        let stream = seed ^ IR_NOISE_STREAM ^ (k as u64).wrapping_mul(0x9e37_79b9);
        expose(scratch.linear(), params, stream, image);
    }

    let (w, h) = (ir_camera.width_px as usize, ir_camera.height_px as usize);
    own.matcher.disparity(
        &stereo.left,
        &stereo.right,
        [w, h],
        &params.matcher(),
        &mut stereo.disparity,
    );
    let focal_baseline = (params.ir_focal_px * params.baseline_m) as f32;
    let (near, far) = (params.min_depth_m as f32, params.max_depth_m as f32);
    fit(&mut stereo.depth_left, w * h, 0.0);
    stereo
        .depth_left
        .par_iter_mut()
        .zip(stereo.disparity.par_iter())
        .for_each(|(z, &d)| {
            let depth = if d > 0.0 { focal_baseline / d } else { 0.0 };
            *z = if (near..=far).contains(&depth) {
                depth
            } else {
                0.0
            };
        });
    register(
        &stereo.depth_left,
        &ir_camera,
        &frame.camera,
        &color_from_left,
        &mut own.bands,
        &mut frame.depth_raw,
    );
    frame.stereo = Some(stereo);
    scratch.stereo = own;
}

/// How much a left pixel's footprint is grown on each side when registered, colour px.
const FOOTPRINT_GROWTH_PX: f64 = 0.1;

/// Depth of the left imager registered into the colour camera: each valid left pixel's
/// footprint (its corners unprojected at its depth) is projected into the colour image and
/// the nearest depth kept per colour pixel; 0 where no left pixel lands.
///
/// The left image is cut into a band of rows per thread, each splatted into an image of
/// its own (the first into `out`, the others into `bands`), and the images are merged by
/// the nearest depth: the same result as one pass, since the nearest of many is the same in
/// any order.
fn register(
    depth_left: &[f32],
    ir: &CameraSpec,
    color: &CameraSpec,
    color_from_left: &Isometry3<f64>,
    bands: &mut Vec<Vec<f32>>,
    out: &mut [f32],
) {
    let h = ir.height_px as usize;
    let count = rayon::current_num_threads().clamp(1, h.max(1));
    let rows = h.div_ceil(count);
    bands.resize_with(count - 1, Vec::new);
    for band in bands.iter_mut() {
        fit(band, out.len(), 0.0);
    }
    let mut images: Vec<&mut [f32]> = std::iter::once(out)
        .chain(bands.iter_mut().map(|b| b.as_mut_slice()))
        .collect();
    images.par_iter_mut().enumerate().for_each(|(k, image)| {
        let first = k * rows;
        splat_rows(
            depth_left,
            ir,
            color,
            color_from_left,
            first..(first + rows).min(h),
            image,
        );
    });
    let Some((out, others)) = images.split_first_mut() else {
        return;
    };
    let cw = color.width_px as usize;
    out.par_chunks_mut(cw).enumerate().for_each(|(y, row)| {
        for other in others.iter() {
            for (slot, &depth) in row.iter_mut().zip(&other[y * cw..(y + 1) * cw]) {
                if depth != 0.0 && (*slot == 0.0 || depth < *slot) {
                    *slot = depth;
                }
            }
        }
    });
}

/// [`register`]'s splatting of the left image's rows `rows` into `out`, which it clears
/// first.
fn splat_rows(
    depth_left: &[f32],
    ir: &CameraSpec,
    color: &CameraSpec,
    color_from_left: &Isometry3<f64>,
    rows: std::ops::Range<usize>,
    out: &mut [f32],
) {
    let w = ir.width_px as usize;
    let (cw, ch) = (color.width_px as i64, color.height_px as i64);
    out.fill(0.0);
    for v in rows {
        for u in 0..w {
            let z = depth_left[v * w + u] as f64;
            if z <= 0.0 {
                continue;
            }
            let corner = |du: f64, dv: f64| {
                let p = color_from_left * ir.unproject([u as f64 + du, v as f64 + dv], z);
                color.project(&p)
            };
            let (Some([u0, v0]), Some([u1, v1])) = (corner(0.0, 0.0), corner(1.0, 1.0)) else {
                continue;
            };
            let centre = color_from_left * ir.unproject([u as f64 + 0.5, v as f64 + 0.5], z);
            let depth = centre.z as f32;
            // The colour pixels whose centres the footprint covers, the footprint grown by
            // a little: neighbours at slightly different depths shift by different
            // parallaxes, and would otherwise leave slivers between their footprints.
            let cover = |a: f64, b: f64| {
                let (lo, hi) = (
                    a.min(b) - FOOTPRINT_GROWTH_PX,
                    a.max(b) + FOOTPRINT_GROWTH_PX,
                );
                let first = (lo - 0.5).ceil() as i64;
                // A footprint smaller than a colour pixel still lands on the nearest one.
                (first, ((hi - 0.5).ceil() as i64).max(first + 1))
            };
            let ((x0, x1), (y0, y1)) = (cover(u0, u1), cover(v0, v1));
            for y in y0.max(0)..y1.min(ch) {
                for x in x0.max(0)..x1.min(cw) {
                    let slot = &mut out[(y * cw + x) as usize];
                    if *slot == 0.0 || depth < *slot {
                        *slot = depth;
                    }
                }
            }
        }
    }
}
