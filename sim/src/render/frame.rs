//! One frame: its outputs, the working buffers kept between frames, and the three passes of
//! [`render`] (camera rays binned by pixel, shading, shadow rays binned around the light).

use nalgebra::Isometry3;
use rapier3d::math::Vector as Vec3;
use rayon::prelude::*;

use super::bvh::{Hit, Ray, TraversalStack};
use super::camera::{CameraSpec, DepthProfile};
use super::scene::{ObjectInfo, RenderScene, Surface};
use super::sensor::{FirstSurface, PixelRng, flying_pixels, sensor_depth};
use super::stereo::{self, StereoImages, StereoScratch};
use super::{
    EPS, GLASS_TRANSMISSION, Illumination, MAX_BOUNCES, ShadowQuery, Tracer, bundle, to_srgb,
};
use crate::SimError;

/// Everything one render produces. Images are row-major, `width × height`.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The camera.
    pub camera: CameraSpec,
    /// Camera pose (optical frame) in the world.
    pub world_from_camera: Isometry3<f64>,
    /// sRGB colour.
    pub rgb: Vec<[u8; 3]>,
    /// Sensor depth along the optical axis, m; 0 is no return.
    pub depth_raw: Vec<f32>,
    /// True depth of the first surface (glass included), m; 0 where nothing is hit.
    pub depth_gt: Vec<f32>,
    /// True depth of the first opaque surface, as if glass were not there, m; 0 where there
    /// is none: what a reading that passes through glass finds.
    pub depth_opaque: Vec<f32>,
    /// Instance id of the first surface's object (1-based), 0 for background.
    pub instance: Vec<u16>,
    /// Category id of the first surface's object (1-based), 0 for background.
    pub category: Vec<u8>,
    /// True unit normal of the first surface in the camera frame, facing the camera.
    pub normal: Vec<[f32; 3]>,
    /// Whether the first surface is transparent.
    pub transparent: Vec<bool>,
    /// Objects with their ground truth; `bbox_px` is filled from the instance mask.
    pub objects: Vec<FrameObject>,
    /// Rays cast for this frame: camera, refraction, reflection, shadow and sensor rays.
    pub rays_cast: u64,
    /// The IR images and disparity of a stereo sensor (`d415`); `None` for the others.
    pub stereo: Option<StereoImages>,
}

impl Frame {
    /// A frame with no images yet: for [`Renderer::render_into`], or to fill from a log.
    pub fn empty(camera: CameraSpec, world_from_camera: Isometry3<f64>) -> Self {
        Self {
            camera,
            world_from_camera,
            rgb: Vec::new(),
            depth_raw: Vec::new(),
            depth_gt: Vec::new(),
            depth_opaque: Vec::new(),
            instance: Vec::new(),
            category: Vec::new(),
            normal: Vec::new(),
            transparent: Vec::new(),
            objects: Vec::new(),
            rays_cast: 0,
            stereo: None,
        }
    }
}

/// An object as seen in one frame.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FrameObject {
    /// World-frame ground truth.
    #[serde(flatten)]
    pub info: ObjectInfo,
    /// Pose of the object in the camera's optical frame.
    #[serde(skip)]
    pub camera_from_object: Isometry3<f64>,
    /// `[u_min, v_min, u_max, v_max]` of its mask pixels, or `None` when it is not visible.
    pub bbox_px: Option<[u32; 4]>,
    /// Visible pixels.
    pub pixels: u32,
}

/// Working buffers of a render, kept by a [`Renderer`] between frames: a camera streams
/// frames of one size, and fresh buffers each frame would cost more in page faults than
/// the tracing itself.
#[derive(Default)]
pub(super) struct Scratch {
    camera: bundle::CameraScratch,
    hits: bundle::CameraHits,
    light: bundle::LightScratch,
    linear: Vec<Vec3>,
    queries: Vec<Vec<ShadowQuery>>,
    points: Vec<Vec3>,
    visibility: Vec<f32>,
    pub(super) stereo: StereoScratch,
}

impl Scratch {
    /// The last pass's linear radiance, row-major.
    pub(super) fn linear(&self) -> &[Vec3] {
        &self.linear
    }
}

/// One image row of a frame's outputs, for the parallel pass.
struct RowOut<'a> {
    depth_raw: &'a mut [f32],
    depth_gt: &'a mut [f32],
    depth_opaque: &'a mut [f32],
    instance: &'a mut [u16],
    category: &'a mut [u8],
    normal: &'a mut [[f32; 3]],
    transparent: &'a mut [bool],
    linear: &'a mut [Vec3],
    queries: &'a mut Vec<ShadowQuery>,
}

/// `buffer` at length `n`, filled with `value` only where it was resized: for buffers whose
/// every element is written next. A buffer too small is allocated anew with `vec!`, which
/// asks the allocator for zeroed memory when `value` is zero: a fresh frame's pages are then
/// not written twice.
pub(super) fn fit<T: Clone>(buffer: &mut Vec<T>, n: usize, value: T) {
    if buffer.len() != n {
        if buffer.capacity() < n {
            *buffer = vec![value; n];
        } else {
            reset(buffer, n, value);
        }
    }
}

/// `buffer` cleared and refilled with `n` copies of `value`, keeping its allocation.
pub(super) fn reset<T: Clone>(buffer: &mut Vec<T>, n: usize, value: T) {
    buffer.clear();
    buffer.resize(n, value);
}

/// A camera's renderer: it owns the working buffers of its frames (the camera's triangle
/// bins, hits, shadow queries, the stereo matcher's images and costs, the projector's
/// pattern), grown to the largest frame it has rendered and reused by every later one. Hold
/// one per camera, or per worker that renders many frames; [`render`] makes a new one for a
/// single frame.
#[derive(Default)]
pub struct Renderer {
    scratch: Scratch,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").finish_non_exhaustive()
    }
}

impl Renderer {
    /// A renderer with no buffers yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Renders `scene` from `world_from_camera` (optical frame: z forward, x right, y down).
    pub fn render(
        &mut self,
        scene: &RenderScene,
        camera: &CameraSpec,
        world_from_camera: &Isometry3<f64>,
        profile: DepthProfile,
        seed: u64,
    ) -> Result<Frame, SimError> {
        let mut frame = Frame::empty(*camera, *world_from_camera);
        self.render_into(scene, camera, world_from_camera, profile, seed, &mut frame)?;
        Ok(frame)
    }

    /// [`render`](Self::render) into an existing frame, reusing its buffers too: for a
    /// camera streaming frames. The result is the same as `render`'s.
    pub fn render_into(
        &mut self,
        scene: &RenderScene,
        camera: &CameraSpec,
        world_from_camera: &Isometry3<f64>,
        profile: DepthProfile,
        seed: u64,
        frame: &mut Frame,
    ) -> Result<(), SimError> {
        camera.validate()?;
        profile.validate()?;
        let scratch = &mut self.scratch;
        let pass = Pass {
            illumination: Illumination::Visible(scene.light),
            profile,
            seed,
            radiance_only: false,
        };
        render_with(scene, camera, world_from_camera, pass, scratch, frame);
        match profile {
            DepthProfile::D415(params) => {
                stereo::stereo_depth(scene, &params, seed, scratch, frame)
            }
            _ => frame.stereo = None,
        }
        Ok(())
    }
}

/// One frame of `scene` from `world_from_camera` with a [`Renderer`] of its own: for a
/// single frame. A camera that renders more holds its renderer.
pub fn render(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    profile: DepthProfile,
    seed: u64,
) -> Result<Frame, SimError> {
    Renderer::new().render(scene, camera, world_from_camera, profile, seed)
}

/// What one pass of the tracer is lit by, and the sensor model and seed of its depth.
#[derive(Clone, Copy)]
pub(super) struct Pass<'a> {
    pub(super) illumination: Illumination<'a>,
    pub(super) profile: DepthProfile,
    pub(super) seed: u64,
    /// Only the linear radiance (`Scratch::linear`) is wanted, as of a stereo sensor's IR
    /// imagers: the frame's images, ground truth and objects are left as they were.
    pub(super) radiance_only: bool,
}

/// One pass of the tracer: `frame` from `camera` at `world_from_camera`. The final linear
/// radiance is left in `scratch.linear`.
pub(super) fn render_with(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    pass: Pass,
    scratch: &mut Scratch,
    frame: &mut Frame,
) {
    let Pass {
        illumination,
        profile,
        seed,
        radiance_only,
    } = pass;
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    frame.camera = *camera;
    frame.world_from_camera = *world_from_camera;
    // The row pass writes every pixel of these.
    fit(&mut frame.depth_raw, w * h, 0.0);
    fit(&mut frame.depth_gt, w * h, 0.0);
    fit(&mut frame.depth_opaque, w * h, 0.0);
    fit(&mut frame.instance, w * h, 0);
    fit(&mut frame.category, w * h, 0);
    fit(&mut frame.normal, w * h, [0.0; 3]);
    fit(&mut frame.transparent, w * h, false);
    fit(&mut scratch.linear, w * h, Vec3::ZERO);
    scratch.queries.resize_with(h, Vec::new);
    for row in &mut scratch.queries {
        row.clear();
    }

    // Camera rays, all from the eye: binned by pixel.
    let Scratch {
        camera: camera_scratch,
        hits,
        light: light_scratch,
        linear,
        queries,
        points,
        visibility,
        stereo: _,
    } = scratch;
    bundle::camera_hits(
        &scene.triangles,
        |t| !scene.is_glass(t),
        camera,
        world_from_camera,
        camera_scratch,
        hits,
    );
    let eye = Eye::new(world_from_camera);
    let traced: u64 = row_outputs(frame, linear, queries)
        .into_par_iter()
        .enumerate()
        .map(|(v, out)| scene.trace_row(v, out, hits, &eye, pass))
        .sum();

    // Shadow rays, all to the light: their points in row order, binned around it.
    let offsets = gather_shadow_points(queries, points);
    bundle::light_visibility(
        &scene.triangles,
        |t| scene.is_glass(t),
        illumination.position(),
        points,
        GLASS_TRANSMISSION,
        EPS,
        light_scratch,
        visibility,
    );
    frame.rays_cast = traced + points.len() as u64;
    if radiance_only {
        add_light(w, linear, queries, &offsets, visibility);
        return;
    }
    finish_rows(frame, linear, queries, &offsets, visibility, profile, seed);
    frame.objects.clear();
    frame
        .objects
        .extend(frame_objects(scene, &frame.instance, w, world_from_camera));
}

/// The camera's origin and its optical frame's axes in the world, in f32 for the per-pixel
/// work.
struct Eye {
    origin: Vec3,
    axes: [Vec3; 3],
}

impl Eye {
    fn new(world_from_camera: &Isometry3<f64>) -> Self {
        let o = world_from_camera.translation.vector;
        let axes = world_from_camera
            .rotation
            .to_rotation_matrix()
            .into_inner()
            .cast::<f32>();
        Self {
            origin: Vec3::new(o.x as f32, o.y as f32, o.z as f32),
            axes: [0, 1, 2].map(|c| Vec3::new(axes[(0, c)], axes[(1, c)], axes[(2, c)])),
        }
    }
}

/// The frame's outputs, and the linear colour and shadow queries, cut into image rows.
fn row_outputs<'a>(
    frame: &'a mut Frame,
    linear: &'a mut [Vec3],
    queries: &'a mut [Vec<ShadowQuery>],
) -> Vec<RowOut<'a>> {
    let w = frame.camera.width_px as usize;
    frame
        .depth_raw
        .chunks_mut(w)
        .zip(frame.depth_gt.chunks_mut(w))
        .zip(frame.depth_opaque.chunks_mut(w))
        .zip(frame.instance.chunks_mut(w))
        .zip(frame.category.chunks_mut(w))
        .zip(frame.normal.chunks_mut(w))
        .zip(frame.transparent.chunks_mut(w))
        .zip(linear.chunks_mut(w))
        .zip(queries.iter_mut())
        .map(
            |(
                (
                    (
                        (((((depth_raw, depth_gt), depth_opaque), instance), category), normal),
                        transparent,
                    ),
                    linear,
                ),
                queries,
            )| RowOut {
                depth_raw,
                depth_gt,
                depth_opaque,
                instance,
                category,
                normal,
                transparent,
                linear,
                queries,
            },
        )
        .collect()
}

impl RenderScene {
    /// Shades row `v` from its binned camera hits: colour (leaving shadow queries), true
    /// depth, ids, normals and the sensor's depth. Returns the rays it cast.
    fn trace_row(
        &self,
        v: usize,
        out: RowOut<'_>,
        hits: &bundle::CameraHits,
        eye: &Eye,
        pass: Pass,
    ) -> u64 {
        let Pass {
            illumination,
            profile,
            seed,
            radiance_only,
        } = pass;
        let w = out.depth_raw.len();
        let [x_axis, y_axis, z_axis] = eye.axes;
        // One camera ray per pixel serves colour, ground truth and the sensor.
        let mut rays = w as u64;
        let mut stack = TraversalStack::default();
        let y = hits.ray_y[v];
        for (u, &x) in hits.ray_x.iter().enumerate() {
            let k = v * w + u;
            // The pixel's ray is `(x, y, 1)` in the optical frame.
            let length = (x * x + y * y + 1.0).sqrt();
            let ray = Ray {
                origin: eye.origin,
                direction: (x_axis * x + y_axis * y + z_axis) / length,
            };
            if !radiance_only {
                out.depth_raw[u] = 0.0;
                out.depth_gt[u] = 0.0;
                out.depth_opaque[u] = 0.0;
                out.instance[u] = 0;
                out.category[u] = 0;
                out.normal[u] = [0.0; 3];
                out.transparent[u] = false;
            }
            if hits.triangle[k] == u32::MAX {
                out.linear[u] = illumination.background(ray.direction);
                continue;
            }
            // The binned depth is the parameter along `(x, y, 1)`; the ray's is metric.
            let gt = hits.depth[k] as f64;
            let hit = Hit {
                t: hits.depth[k] * length,
                triangle: hits.triangle[k],
            };
            let mut tracer = Tracer {
                illumination,
                pixel: k as u32,
                rays: &mut rays,
                queries: out.queries,
                stack: &mut stack,
            };
            out.linear[u] = self.shade(&ray, &hit, MAX_BOUNCES, 1.0, Vec3::ONE, &mut tracer);
            if radiance_only {
                continue;
            }
            let geometric = self.normals[hit.triangle as usize];
            let facing = if geometric.dot(ray.direction) < 0.0 {
                geometric
            } else {
                -geometric
            };
            out.depth_gt[u] = gt as f32;
            let opaque = hits.opaque_depth[k];
            out.depth_opaque[u] = if opaque.is_finite() { opaque } else { 0.0 };
            out.normal[u] = [x_axis.dot(facing), y_axis.dot(facing), z_axis.dot(facing)];
            let surface = match self.surfaces[self.surface_of[hit.triangle as usize] as usize] {
                Surface::Opaque { .. } => FirstSurface::Opaque,
                Surface::Glass {
                    instance, category, ..
                } => {
                    out.instance[u] = instance;
                    out.category[u] = category;
                    out.transparent[u] = true;
                    FirstSurface::Glass {
                        cos_i: (-ray.direction.dot(facing)).clamp(0.0, 1.0) as f64,
                        behind: hits.opaque_depth[k] as f64,
                    }
                }
            };
            let mut rng = PixelRng::new(seed, k as u64);
            out.depth_raw[u] = sensor_depth(profile, surface, gt, &mut rng);
        }
        rays
    }
}

/// Copies the shadow queries' points, row after row, into `points`; returns where each row's
/// points start.
fn gather_shadow_points(queries: &[Vec<ShadowQuery>], points: &mut Vec<Vec3>) -> Vec<usize> {
    let mut offsets = Vec::with_capacity(queries.len());
    let mut offset = 0;
    for row in queries {
        offsets.push(offset);
        offset += row.len();
    }
    fit(points, offset, Vec3::ZERO);
    let mut row_points = Vec::with_capacity(queries.len());
    let mut rest = &mut points[..];
    for row in queries {
        let (these, others) = std::mem::take(&mut rest).split_at_mut(row.len());
        row_points.push(these);
        rest = others;
    }
    queries
        .par_iter()
        .zip(row_points)
        .for_each(|(row, points)| {
            for (query, point) in row.iter().zip(points) {
                *point = query.point;
            }
        });
    offsets
}

/// Adds to row `v` of the linear radiance (`w` wide) its shadow queries' light.
#[inline(always)]
fn add_row_light(v: usize, w: usize, linear: &mut [Vec3], queries: &[ShadowQuery], light: &[f32]) {
    for (query, light) in queries.iter().zip(light) {
        linear[query.pixel as usize - v * w] += query.gain * *light;
    }
}

/// Each row adds its points' light: all a radiance-only pass needs.
fn add_light(
    w: usize,
    linear: &mut [Vec3],
    queries: &[Vec<ShadowQuery>],
    offsets: &[usize],
    visibility: &[f32],
) {
    linear
        .par_chunks_mut(w)
        .zip(queries.par_iter())
        .zip(offsets)
        .enumerate()
        .for_each(|(v, ((linear, queries), &offset))| {
            add_row_light(v, w, linear, queries, &visibility[offset..]);
        });
}

/// Each row adds its points' light and converts to sRGB, and with the `l515` profile blends
/// its flying pixels.
fn finish_rows(
    frame: &mut Frame,
    linear: &mut [Vec3],
    queries: &[Vec<ShadowQuery>],
    offsets: &[usize],
    visibility: &[f32],
    profile: DepthProfile,
    seed: u64,
) {
    let (w, h) = (
        frame.camera.width_px as usize,
        frame.camera.height_px as usize,
    );
    fit(&mut frame.rgb, w * h, [0; 3]);
    let gt = &frame.depth_gt;
    frame
        .rgb
        .par_chunks_mut(w)
        .zip(linear.par_chunks_mut(w))
        .zip(frame.depth_raw.par_chunks_mut(w))
        .zip(queries.par_iter())
        .zip(offsets)
        .enumerate()
        .for_each(|(v, ((((rgb, linear), raw), queries), &offset))| {
            add_row_light(v, w, linear, queries, &visibility[offset..]);
            for (out, colour) in rgb.iter_mut().zip(linear.iter()) {
                *out = [to_srgb(colour.x), to_srgb(colour.y), to_srgb(colour.z)];
            }
            if profile == DepthProfile::L515 {
                flying_pixels(v, raw, gt, h, seed);
            }
        });
}

/// The scene's objects as `instance` (row-major, `w` wide) shows them: visible pixels and
/// their box.
fn frame_objects<'a>(
    scene: &'a RenderScene,
    instance: &[u16],
    w: usize,
    world_from_camera: &'a Isometry3<f64>,
) -> impl Iterator<Item = FrameObject> + 'a {
    let mut boxes: Vec<(u32, Option<[u32; 4]>)> = vec![(0, None); scene.objects.len() + 1];
    for (i, &id) in instance.iter().enumerate() {
        if id == 0 {
            continue;
        }
        if let Some((count, bbox)) = boxes.get_mut(id as usize) {
            let (u, v) = ((i % w) as u32, (i / w) as u32);
            *count += 1;
            *bbox = Some(match *bbox {
                None => [u, v, u, v],
                Some([a, b, c, d]) => [a.min(u), b.min(v), c.max(u), d.max(v)],
            });
        }
    }
    scene.objects.iter().map(move |info| {
        let (pixels, bbox_px) = boxes.get(info.id as usize).copied().unwrap_or((0, None));
        FrameObject {
            info: info.clone(),
            camera_from_object: world_from_camera.inverse() * info.world_from_object,
            bbox_px,
            pixels,
        }
    })
}

/// Casts one closest-hit ray per pixel (no shading), returning how many hit: the raw ray-cast
/// throughput of the scene's BVH, for benchmarks.
pub fn cast_primary_rays(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
) -> usize {
    let rotation = world_from_camera.rotation;
    let o = world_from_camera.translation.vector;
    let origin = Vec3::new(o.x as f32, o.y as f32, o.z as f32);
    (0..camera.height_px as usize)
        .into_par_iter()
        .map(|v| {
            (0..camera.width_px as usize)
                .filter(|&u| {
                    let pixel = [u as f64 + 0.5, v as f64 + 0.5];
                    let d = rotation * camera.unproject(pixel, 1.0).coords.normalize();
                    let ray = Ray {
                        origin,
                        direction: Vec3::new(d.x as f32, d.y as f32, d.z as f32),
                    };
                    scene.bvh.cast(&ray, EPS, f32::MAX).is_some()
                })
                .count()
        })
        .sum()
}
