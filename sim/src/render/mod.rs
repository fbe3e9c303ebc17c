//! The synthetic RGB-D camera: a CPU ray tracer with refraction through glass, a depth sensor
//! model that fails on glass the way real sensors do, and ground truth for training.
//!
//! One [`render`] call casts a ray per pixel through the pinhole [`CameraSpec`] into a
//! [`RenderScene`] and returns a [`Frame`]: RGB, raw sensor depth, true depth, instance and
//! category ids, true normals and the transparent-pixel mask, plus per object its pose, scale
//! and 2D box.
//!
//! A frame is traced in three passes, each in parallel with rayon:
//! 1. camera rays, which all leave the eye, are intersected by binning the triangles under
//!    their projections in the image;
//! 2. each pixel is shaded, glass followed through its reflection and refraction rays (cast
//!    into a BVH; a ray inside glass first only a wall's reach), and every lit point leaves a
//!    shadow query;
//! 3. shadow rays, which all reach the point light, are intersected by binning the triangles
//!    on a cube map around the light, and the light they find is added to their pixels.

mod bundle;
mod bvh;
mod camera;
mod scene;

pub use bvh::{Bvh, Hit, Ray, TraversalStack};
pub use camera::{
    CameraSpec, DepthProfile, FLYING_PIXEL_JUMP_M, FLYING_PIXEL_PROBABILITY, L515_PASS_THROUGH,
    L515_QUANTUM_M, L515_SPECULAR_PEAK, MAX_RANGE_M, l515_sigma_m,
};
pub use scene::{Light, LinkMesh, ObjectInfo, RenderScene, Surface, Texture, robot_visual_meshes};

use nalgebra::{Isometry3, Vector3};
use rapier3d::math::Vector as Vec3;
use rayon::prelude::*;

use crate::SimError;

/// Largest number of glass interfaces a camera ray follows (reflections and refractions).
pub const MAX_BOUNCES: u32 = 6;

/// Fraction of the light a shadow ray keeps per glass surface it crosses.
pub const GLASS_TRANSMISSION: f32 = 0.82;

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
}

impl Frame {
    /// A frame with no images yet: for [`render_into`], or to fill from a log.
    pub fn empty(camera: CameraSpec, world_from_camera: Isometry3<f64>) -> Self {
        Self {
            camera,
            world_from_camera,
            rgb: Vec::new(),
            depth_raw: Vec::new(),
            depth_gt: Vec::new(),
            instance: Vec::new(),
            category: Vec::new(),
            normal: Vec::new(),
            transparent: Vec::new(),
            objects: Vec::new(),
            rays_cast: 0,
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

/// A small deterministic per-pixel random stream (SplitMix64), independent of threads.
struct PixelRng(u64);

impl PixelRng {
    fn new(seed: u64, pixel: u64) -> Self {
        Self(seed ^ pixel.wrapping_mul(0x9e37_79b9_7f4a_7c15))
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A standard normal draw (Marsaglia's polar method: no trigonometry).
    fn gaussian(&mut self) -> f64 {
        loop {
            let (u, v) = (2.0 * self.uniform() - 1.0, 2.0 * self.uniform() - 1.0);
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                return u * (-2.0 * s.ln() / s).sqrt();
            }
        }
    }
}

/// `x.round()`, without the library call that targets lacking SSE4.1 make of it: for
/// `0 ≤ x < 2⁵¹`, `x + 0.5` is exact past one half, so truncating it rounds half away from
/// zero.
fn round_half_away(x: f64) -> f64 {
    if (0.5..2.0f64.powi(51)).contains(&x) {
        (x + 0.5) as i64 as f64
    } else if (0.0..0.5).contains(&x) {
        0.0
    } else {
        x.round()
    }
}

/// `x.floor()`, without the library call either: the same value for every finite `x` (those
/// past `2²³` are whole already), up to the sign of a zero.
fn floor(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        if t > x { t - 1.0 } else { t }
    } else {
        x.floor()
    }
}

const EPS: f32 = 1e-4;

/// Reach of the first cast of a ray inside glass, m: a few wall thicknesses.
const WALL_PROBE_M: f32 = 0.015;

fn hash2(x: i64, y: i64) -> f32 {
    let mut h = (x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (y as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    h = (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    ((h >> 40) as f32) / (1u64 << 24) as f32
}

fn value_noise(x: f32, y: f32) -> f32 {
    let (xi, yi) = (floor(x), floor(y));
    let (fx, fy) = (x - xi, y - yi);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (xi, yi) = (xi as i64, yi as i64);
    let a = hash2(xi, yi) + (hash2(xi + 1, yi) - hash2(xi, yi)) * sx;
    let b = hash2(xi, yi + 1) + (hash2(xi + 1, yi + 1) - hash2(xi, yi + 1)) * sx;
    a + (b - a) * sy
}

fn texture(texture: Texture, albedo: [f32; 3], p: Vec3, n: Vec3) -> Vec3 {
    let base = Vec3::new(albedo[0], albedo[1], albedo[2]);
    // Vertical faces are textured in their own plane.
    let p = if n.z.abs() < 0.7 {
        Vec3::new(p.x + p.y, p.z, 0.0)
    } else {
        p
    };
    let factor = match texture {
        Texture::Plain => 1.0,
        Texture::Wood => {
            let grain =
                (60.0 * p.x + 4.0 * (9.0 * p.y).sin() + 2.0 * value_noise(3.0 * p.x, 20.0 * p.y))
                    .sin();
            0.65 + 0.35 * grain * grain
        }
        Texture::Checker(size) => {
            let parity = (floor(p.x / size) + floor(p.y / size)) as i64 & 1;
            if parity == 0 { 1.0 } else { 0.35 }
        }
        Texture::Noise(size) => 0.45 + 0.55 * value_noise(p.x / size, p.y / size),
    };
    base * factor
}

fn background(direction: Vec3) -> Vec3 {
    let t = 0.5 * (direction.z + 1.0);
    Vec3::new(0.62, 0.64, 0.68) * (1.0 - t) + Vec3::new(0.85, 0.87, 0.9) * t
}

fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - n * (2.0 * d.dot(n))
}

/// Refraction of unit `d` through a surface with unit normal `n` facing against `d`, for the
/// ratio `eta = n_from / n_to`; `None` on total internal reflection.
fn refract(d: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    (k >= 0.0).then(|| (d * eta + n * (eta * cos_i - k.sqrt())).normalize())
}

/// A point whose light from the point light is still to be found, and what that light adds
/// to its pixel's colour.
struct ShadowQuery {
    /// The shading point, lifted off its surface.
    point: Vec3,
    pixel: u32,
    /// Linear RGB the pixel gains at full light.
    gain: Vec3,
}

/// One pixel's tracing state: rays cast so far and the shadow queries it leaves.
struct Tracer<'a> {
    pixel: u32,
    rays: &'a mut u64,
    queries: &'a mut Vec<ShadowQuery>,
    stack: &'a mut TraversalStack,
}

impl RenderScene {
    /// Radiance along `ray` without the point light's direct term, following glass up to
    /// `depth` more interfaces; `throughput` is the share of it that reaches the pixel, and
    /// `inside` says the ray travels inside glass.
    fn trace(
        &self,
        ray: &Ray,
        depth: u32,
        weight: f32,
        throughput: Vec3,
        inside: bool,
        tracer: &mut Tracer,
    ) -> Vec3 {
        *tracer.rays += 1;
        // A ray inside glass almost always leaves through the wall it entered, within a few
        // millimetres: a short cast finds that exit while the hierarchy's far boxes are
        // culled, and only a ray that finds nothing so close is cast again in full. The hit
        // is the same either way.
        let stack = &mut *tracer.stack;
        let hit = if inside {
            self.bvh
                .cast_with(ray, EPS, WALL_PROBE_M, |_| true, stack)
                .or_else(|| self.bvh.cast_with(ray, EPS, f32::MAX, |_| true, stack))
        } else {
            self.bvh.cast_with(ray, EPS, f32::MAX, |_| true, stack)
        };
        match hit {
            Some(hit) => self.shade(ray, &hit, depth, weight, throughput, tracer),
            None => background(ray.direction),
        }
    }

    /// Radiance leaving the surface `hit` along `-ray`, less the point light's direct term:
    /// that term depends on the light being visible, so it is left as a [`ShadowQuery`]
    /// (all shadow rays are cast together afterwards, see [`bundle::light_visibility`]).
    #[inline(always)]
    fn shade(
        &self,
        ray: &Ray,
        hit: &Hit,
        depth: u32,
        weight: f32,
        throughput: Vec3,
        tracer: &mut Tracer,
    ) -> Vec3 {
        let p = ray.origin + ray.direction * hit.t;
        let geometric = self.normals[hit.triangle as usize];
        let n = if geometric.dot(ray.direction) < 0.0 {
            geometric
        } else {
            -geometric
        };
        let to_light = (self.light.position - p).normalize();
        match self.surfaces[self.surface_of[hit.triangle as usize] as usize] {
            Surface::Opaque {
                albedo,
                texture: tex,
                specular,
            } => {
                let base = texture(tex, albedo, p, n);
                let diffuse = n.dot(to_light).max(0.0);
                // Surfaces facing away from the light need no shadow ray.
                if diffuse > 0.0 {
                    let half = (to_light - ray.direction).normalize();
                    let spec = n.dot(half).max(0.0).powi(32) * specular;
                    let lit = (base * (0.8 * diffuse) + Vec3::splat(spec)) * self.light.intensity;
                    tracer.queries.push(ShadowQuery {
                        point: p + n * EPS,
                        pixel: tracer.pixel,
                        gain: throughput * lit,
                    });
                }
                base * 0.28
            }
            Surface::Glass { ior, tint, .. } => {
                let tint = Vec3::new(tint[0], tint[1], tint[2]);
                let half = (to_light - ray.direction).normalize();
                let highlight =
                    Vec3::splat(n.dot(half).max(0.0).powi(200) * 0.9 * self.light.intensity);
                if depth == 0 || weight < 0.02 {
                    return background(ray.direction) * tint + highlight;
                }
                let entering = geometric.dot(ray.direction) < 0.0;
                let eta = if entering { 1.0 / ior } else { ior };
                let cos_i = (-ray.direction.dot(n)).clamp(0.0, 1.0);
                let r0 = ((1.0 - ior) / (1.0 + ior)).powi(2);
                let schlick = r0 + (1.0 - r0) * (1.0 - cos_i).powi(5);
                let reflected = Ray {
                    origin: p + n * EPS,
                    direction: reflect(ray.direction, n),
                };
                match refract(ray.direction, n, eta) {
                    Some(direction) => {
                        let refracted = Ray {
                            origin: p - n * EPS,
                            direction,
                        };
                        let share = tint * (1.0 - schlick);
                        let transmitted = self.trace(
                            &refracted,
                            depth - 1,
                            weight * (1.0 - schlick),
                            throughput * share,
                            entering,
                            tracer,
                        );
                        // The reflection is traced at the first interface only; deeper ones
                        // mirror the background, which keeps a glass pixel to one refraction
                        // chain instead of a tree of rays.
                        let mirrored = if depth == MAX_BOUNCES && weight * schlick > 0.02 {
                            self.trace(
                                &reflected,
                                depth - 1,
                                weight * schlick,
                                throughput * schlick,
                                false,
                                tracer,
                            )
                        } else {
                            background(reflected.direction)
                        };
                        mirrored * schlick + transmitted * share + highlight
                    }
                    None => {
                        self.trace(&reflected, depth - 1, weight, throughput, !entering, tracer)
                            + highlight
                    }
                }
            }
        }
    }
}

/// Steps of the linear-to-sRGB table, finer than the 8-bit output needs.
const SRGB_STEPS: usize = 4096;

/// The sRGB transfer curve, tabulated once.
static SRGB: std::sync::LazyLock<Vec<u8>> = std::sync::LazyLock::new(|| {
    (0..SRGB_STEPS)
        .map(|k| {
            let c = k as f32 / (SRGB_STEPS - 1) as f32;
            let s = if c <= 0.003_130_8 {
                12.92 * c
            } else {
                1.055 * c.powf(1.0 / 2.4) - 0.055
            };
            (s * 255.0 + 0.5) as u8
        })
        .collect()
});

fn to_srgb(c: f32) -> u8 {
    // Through `i32`, whose conversion is one instruction; the value is at most the table's.
    let k = (c.clamp(0.0, 1.0) * (SRGB_STEPS - 1) as f32 + 0.5) as i32 as usize;
    SRGB[k.min(SRGB_STEPS - 1)]
}

/// Working buffers of a render, kept per calling thread between frames: a camera streams
/// frames of one size, and fresh buffers each frame would cost more in page faults than
/// the tracing itself.
#[derive(Default)]
struct Scratch {
    camera: bundle::CameraScratch,
    hits: bundle::CameraHits,
    light: bundle::LightScratch,
    linear: Vec<Vec3>,
    queries: Vec<Vec<ShadowQuery>>,
    points: Vec<Vec3>,
    visibility: Vec<f32>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

/// One image row of a frame's outputs, for the parallel pass.
struct RowOut<'a> {
    depth_raw: &'a mut [f32],
    depth_gt: &'a mut [f32],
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
fn fit<T: Clone>(buffer: &mut Vec<T>, n: usize, value: T) {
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

/// Blends row `v` of the raw depth across depth edges of the true depth `gt`: the flying
/// pixels of a real sensor.
fn flying_pixels(v: usize, raw: &mut [f32], gt: &[f32], h: usize, seed: u64) {
    let w = raw.len();
    let row = &gt[v * w..(v + 1) * w];
    let above = v.checked_sub(1).map(|a| &gt[a * w..(a + 1) * w]);
    let below = (v + 1 < h).then(|| &gt[(v + 1) * w..(v + 2) * w]);
    for (u, raw) in raw.iter_mut().enumerate() {
        let z = row[u];
        if *raw == 0.0 || z == 0.0 {
            continue;
        }
        // The farthest 4-neighbour across a depth edge, if any.
        let mut far = 0.0f32;
        let mut across = |n: f32| {
            if n > 0.0 && (n - z).abs() as f64 > FLYING_PIXEL_JUMP_M {
                far = far.max(n);
            }
        };
        if u + 1 < w {
            across(row[u + 1]);
        }
        if u > 0 {
            across(row[u - 1]);
        }
        if let Some(below) = below {
            across(below[u]);
        }
        if let Some(above) = above {
            across(above[u]);
        }
        if far > 0.0 {
            let mut rng = PixelRng::new(seed ^ 0xf1_f1, (v * w + u) as u64);
            if rng.uniform() < FLYING_PIXEL_PROBABILITY {
                let a = rng.uniform() as f32;
                *raw = a * *raw + (1.0 - a) * far;
            }
        }
    }
}

/// Renders `scene` from `world_from_camera` (optical frame: z forward, x right, y down).
pub fn render(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    profile: DepthProfile,
    seed: u64,
) -> Result<Frame, SimError> {
    let mut frame = Frame::empty(*camera, *world_from_camera);
    render_into(scene, camera, world_from_camera, profile, seed, &mut frame)?;
    Ok(frame)
}

/// [`render`] into an existing frame, reusing its buffers: for a camera streaming frames.
/// The result is the same as [`render`]'s.
pub fn render_into(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    profile: DepthProfile,
    seed: u64,
    frame: &mut Frame,
) -> Result<(), SimError> {
    camera.validate()?;
    SCRATCH.with_borrow_mut(|scratch| {
        render_with(
            scene,
            camera,
            world_from_camera,
            profile,
            seed,
            scratch,
            frame,
        )
    });
    Ok(())
}

fn render_with(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    profile: DepthProfile,
    seed: u64,
    scratch: &mut Scratch,
    frame: &mut Frame,
) {
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let rotation = world_from_camera.rotation;
    let origin = world_from_camera.translation.vector;
    let origin = Vec3::new(origin.x as f32, origin.y as f32, origin.z as f32);
    // The optical frame's axes in the world, by column, in f32 for the per-pixel work.
    let axes = rotation.to_rotation_matrix().into_inner().cast::<f32>();
    let [x_axis, y_axis, z_axis] =
        [0, 1, 2].map(|c| Vec3::new(axes[(0, c)], axes[(1, c)], axes[(2, c)]));
    frame.camera = *camera;
    frame.world_from_camera = *world_from_camera;
    // The row pass writes every pixel of these.
    fit(&mut frame.depth_raw, w * h, 0.0);
    fit(&mut frame.depth_gt, w * h, 0.0);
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
    } = scratch;
    bundle::camera_hits(
        &scene.triangles,
        |t| !scene.is_glass(t),
        camera,
        world_from_camera,
        camera_scratch,
        hits,
    );
    let hits = &*hits;
    let rows: Vec<RowOut> = frame
        .depth_raw
        .chunks_mut(w)
        .zip(frame.depth_gt.chunks_mut(w))
        .zip(frame.instance.chunks_mut(w))
        .zip(frame.category.chunks_mut(w))
        .zip(frame.normal.chunks_mut(w))
        .zip(frame.transparent.chunks_mut(w))
        .zip(linear.chunks_mut(w))
        .zip(queries.iter_mut())
        .map(
            |(
                ((((((depth_raw, depth_gt), instance), category), normal), transparent), linear),
                queries,
            )| RowOut {
                depth_raw,
                depth_gt,
                instance,
                category,
                normal,
                transparent,
                linear,
                queries,
            },
        )
        .collect();
    let traced: u64 = rows
        .into_par_iter()
        .enumerate()
        .map(|(v, out)| {
            // One camera ray per pixel serves colour, ground truth and the sensor.
            let mut rays = w as u64;
            let mut stack = TraversalStack::default();
            let y = hits.ray_y[v];
            for (u, &x) in hits.ray_x.iter().enumerate() {
                let k = v * w + u;
                // The pixel's ray is `(x, y, 1)` in the optical frame.
                let length = (x * x + y * y + 1.0).sqrt();
                let ray = Ray {
                    origin,
                    direction: (x_axis * x + y_axis * y + z_axis) / length,
                };
                out.depth_raw[u] = 0.0;
                out.depth_gt[u] = 0.0;
                out.instance[u] = 0;
                out.category[u] = 0;
                out.normal[u] = [0.0; 3];
                out.transparent[u] = false;
                if hits.triangle[k] == u32::MAX {
                    out.linear[u] = background(ray.direction);
                    continue;
                }
                // The binned depth is the parameter along `(x, y, 1)`; the ray's is metric.
                let gt = hits.depth[k] as f64;
                let hit = Hit {
                    t: hits.depth[k] * length,
                    triangle: hits.triangle[k],
                };
                let mut tracer = Tracer {
                    pixel: k as u32,
                    rays: &mut rays,
                    queries: out.queries,
                    stack: &mut stack,
                };
                out.linear[u] = scene.shade(&ray, &hit, MAX_BOUNCES, 1.0, Vec3::ONE, &mut tracer);
                let geometric = scene.normals[hit.triangle as usize];
                let facing = if geometric.dot(ray.direction) < 0.0 {
                    geometric
                } else {
                    -geometric
                };
                out.depth_gt[u] = gt as f32;
                out.normal[u] = [x_axis.dot(facing), y_axis.dot(facing), z_axis.dot(facing)];
                let mut rng = PixelRng::new(seed, k as u64);
                let noisy = |z: f64, rng: &mut PixelRng| {
                    let z = z + l515_sigma_m(z) * rng.gaussian();
                    (round_half_away(z / L515_QUANTUM_M) * L515_QUANTUM_M).max(0.0)
                };
                match scene.surfaces[scene.surface_of[hit.triangle as usize] as usize] {
                    Surface::Opaque { .. } => {
                        out.depth_raw[u] = match profile {
                            DepthProfile::Ideal => gt as f32,
                            DepthProfile::L515 if gt <= MAX_RANGE_M => noisy(gt, &mut rng) as f32,
                            DepthProfile::L515 => 0.0,
                        };
                    }
                    Surface::Glass {
                        instance, category, ..
                    } => {
                        out.instance[u] = instance;
                        out.category[u] = category;
                        out.transparent[u] = true;
                        out.depth_raw[u] = match profile {
                            DepthProfile::Ideal => gt as f32,
                            DepthProfile::L515 => {
                                let cos_i = (-ray.direction.dot(facing)).clamp(0.0, 1.0) as f64;
                                // Pass-through reads the first opaque surface behind the glass.
                                let behind = hits.opaque_depth[k] as f64;
                                if rng.uniform() < L515_SPECULAR_PEAK * cos_i.powi(8) {
                                    noisy(gt, &mut rng) as f32
                                } else if rng.uniform() < L515_PASS_THROUGH && behind.is_finite() {
                                    Some(noisy(behind, &mut rng))
                                        .filter(|z| *z <= MAX_RANGE_M)
                                        .unwrap_or(0.0) as f32
                                } else {
                                    0.0
                                }
                            }
                        };
                    }
                }
            }
            rays
        })
        .sum();

    // Shadow rays, all to the light: their points in row order, binned around it.
    let mut offsets = Vec::with_capacity(h);
    let mut offset = 0;
    for row in queries.iter() {
        offsets.push(offset);
        offset += row.len();
    }
    fit(points, offset, Vec3::ZERO);
    let mut row_points = Vec::with_capacity(h);
    let mut rest = &mut points[..];
    for row in queries.iter() {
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
    bundle::light_visibility(
        &scene.triangles,
        |t| scene.is_glass(t),
        scene.light.position,
        points,
        GLASS_TRANSMISSION,
        EPS,
        light_scratch,
        visibility,
    );
    frame.rays_cast = traced + points.len() as u64;
    // Each row adds its points' light and converts to sRGB, and with the `l515` profile
    // blends its flying pixels.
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
        .for_each(|(v, ((((rgb, linear), raw), queries), offset))| {
            for (query, light) in queries.iter().zip(&visibility[offset..]) {
                linear[query.pixel as usize - v * w] += query.gain * *light;
            }
            for (out, colour) in rgb.iter_mut().zip(linear.iter()) {
                *out = [to_srgb(colour.x), to_srgb(colour.y), to_srgb(colour.z)];
            }
            if profile == DepthProfile::L515 {
                flying_pixels(v, raw, gt, h, seed);
            }
        });

    // Per object: visible pixels and their box.
    let mut boxes: Vec<(u32, Option<[u32; 4]>)> = vec![(0, None); scene.objects.len() + 1];
    for (i, &id) in frame.instance.iter().enumerate() {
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
    frame.objects.clear();
    frame.objects.extend(scene.objects.iter().map(|info| {
        let (pixels, bbox_px) = boxes.get(info.id as usize).copied().unwrap_or((0, None));
        FrameObject {
            info: info.clone(),
            camera_from_object: world_from_camera.inverse() * info.world_from_object,
            bbox_px,
            pixels,
        }
    }));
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
                    let d = rotation
                        * Vector3::new(
                            (u as f64 + 0.5 - camera.cx) / camera.fx,
                            (v as f64 + 0.5 - camera.cy) / camera.fy,
                            1.0,
                        )
                        .normalize();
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
