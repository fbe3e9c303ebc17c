//! The synthetic RGB-D camera: a CPU ray tracer with refraction through glass, a depth sensor
//! model that fails on glass the way real sensors do, and ground truth for training.
//!
//! One [`render`] call casts a ray per pixel through the pinhole [`CameraSpec`] into a
//! [`RenderScene`] (a BVH over the world's triangles, rows in parallel with rayon) and returns
//! a [`Frame`]: RGB, raw sensor depth, true depth, instance and category ids, true normals and
//! the transparent-pixel mask, plus per object its pose, scale and 2D box.

mod bvh;
mod camera;
mod scene;

pub use bvh::{Bvh, Hit, Ray};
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
    fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

const EPS: f32 = 1e-4;

fn hash2(x: i64, y: i64) -> f32 {
    let mut h = (x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (y as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    h = (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    ((h >> 40) as f32) / (1u64 << 24) as f32
}

fn value_noise(x: f32, y: f32) -> f32 {
    let (xi, yi) = (x.floor(), y.floor());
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
            let parity = ((p.x / size).floor() + (p.y / size).floor()) as i64 & 1;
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

impl RenderScene {
    /// Light reaching `p` from the point light: none past an opaque surface, and
    /// [`GLASS_TRANSMISSION`] per glass surface crossed (one traversal, stopping at the first
    /// opaque hit).
    fn shadow(&self, p: Vec3, rays: &mut u64) -> f32 {
        let to_light = self.light.position - p;
        let distance = to_light.length();
        let ray = Ray {
            origin: p,
            direction: to_light / distance,
        };
        *rays += 1;
        let mut crossed = 0;
        let blocked = self.bvh.any_hit(&ray, EPS, distance, |triangle, _| {
            match self.surfaces[self.surface_of[triangle as usize] as usize] {
                Surface::Glass { .. } => {
                    crossed += 1;
                    false
                }
                Surface::Opaque { .. } => true,
            }
        });
        if blocked {
            0.0
        } else {
            GLASS_TRANSMISSION.powi(crossed)
        }
    }

    /// Radiance along `ray`, following glass up to `depth` more interfaces.
    fn trace(&self, ray: &Ray, depth: u32, weight: f32, rays: &mut u64) -> Vec3 {
        *rays += 1;
        match self.bvh.cast(ray, EPS, f32::MAX) {
            Some(hit) => self.shade(ray, &hit, depth, weight, rays),
            None => background(ray.direction),
        }
    }

    /// Radiance leaving the surface `hit` along `-ray`.
    fn shade(&self, ray: &Ray, hit: &Hit, depth: u32, weight: f32, rays: &mut u64) -> Vec3 {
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
                let lit = if diffuse > 0.0 {
                    self.shadow(p + n * EPS, rays) * self.light.intensity
                } else {
                    0.0
                };
                let half = (to_light - ray.direction).normalize();
                let spec = n.dot(half).max(0.0).powi(32) * specular;
                base * (0.28 + 0.8 * diffuse * lit) + Vec3::splat(spec * lit)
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
                        let transmitted =
                            self.trace(&refracted, depth - 1, weight * (1.0 - schlick), rays);
                        // The reflection is traced at the first interface only; deeper ones
                        // mirror the background, which keeps a glass pixel to one refraction
                        // chain instead of a tree of rays.
                        let mirrored = if depth == MAX_BOUNCES && weight * schlick > 0.02 {
                            self.trace(&reflected, depth - 1, weight * schlick, rays)
                        } else {
                            background(reflected.direction)
                        };
                        mirrored * schlick + transmitted * tint * (1.0 - schlick) + highlight
                    }
                    None => self.trace(&reflected, depth - 1, weight, rays) + highlight,
                }
            }
        }
    }

    /// The first opaque surface along `ray`, passing through glass: distance, m.
    fn first_opaque(&self, ray: &Ray, t_min: f32, rays: &mut u64) -> Option<f32> {
        *rays += 1;
        let opaque = |triangle: u32| {
            matches!(
                self.surfaces[self.surface_of[triangle as usize] as usize],
                Surface::Opaque { .. }
            )
        };
        self.bvh
            .cast_filtered(ray, t_min, f32::MAX, opaque)
            .map(|hit| hit.t)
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
    let k = (c.clamp(0.0, 1.0) * (SRGB_STEPS - 1) as f32 + 0.5) as usize;
    SRGB[k.min(SRGB_STEPS - 1)]
}

/// Per-pixel result of the parallel pass.
#[derive(Clone, Copy, Default)]
struct PixelOut {
    rgb: [u8; 3],
    depth_raw: f32,
    depth_gt: f32,
    instance: u16,
    category: u8,
    normal: [f32; 3],
    transparent: bool,
}

/// Renders `scene` from `world_from_camera` (optical frame: z forward, x right, y down).
pub fn render(
    scene: &RenderScene,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    profile: DepthProfile,
    seed: u64,
) -> Result<Frame, SimError> {
    camera.validate()?;
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let rotation = world_from_camera.rotation;
    let origin = world_from_camera.translation.vector;
    let origin = Vec3::new(origin.x as f32, origin.y as f32, origin.z as f32);
    let camera_from_world = rotation.inverse();

    let mut pixels = vec![PixelOut::default(); w * h];
    let rays_cast: u64 = pixels
        .par_chunks_mut(w)
        .enumerate()
        .map(|(v, row)| {
            let mut rays = 0u64;
            for (u, out) in row.iter_mut().enumerate() {
                let d_cam = Vector3::new(
                    (u as f64 + 0.5 - camera.cx) / camera.fx,
                    (v as f64 + 0.5 - camera.cy) / camera.fy,
                    1.0,
                )
                .normalize();
                let d = rotation * d_cam;
                let ray = Ray {
                    origin,
                    direction: Vec3::new(d.x as f32, d.y as f32, d.z as f32),
                };
                // One camera ray serves colour, ground truth and the sensor.
                rays += 1;
                let Some(hit) = scene.bvh.cast(&ray, EPS, f32::MAX) else {
                    let colour = background(ray.direction);
                    out.rgb = [to_srgb(colour.x), to_srgb(colour.y), to_srgb(colour.z)];
                    continue;
                };
                let colour = scene.shade(&ray, &hit, MAX_BOUNCES, 1.0, &mut rays);
                out.rgb = [to_srgb(colour.x), to_srgb(colour.y), to_srgb(colour.z)];
                // Depth is along the optical axis: t · cos of the ray's angle to it.
                let z_of = |t: f32| t as f64 * d_cam.z;
                let gt = z_of(hit.t);
                let geometric = scene.normals[hit.triangle as usize];
                let facing = if geometric.dot(ray.direction) < 0.0 {
                    geometric
                } else {
                    -geometric
                };
                let nc = camera_from_world
                    * Vector3::new(facing.x as f64, facing.y as f64, facing.z as f64);
                out.depth_gt = gt as f32;
                out.normal = [nc.x as f32, nc.y as f32, nc.z as f32];
                let mut rng = PixelRng::new(seed, (v * w + u) as u64);
                let noisy = |z: f64, rng: &mut PixelRng| {
                    let z = z + l515_sigma_m(z) * rng.gaussian();
                    ((z / L515_QUANTUM_M).round() * L515_QUANTUM_M).max(0.0)
                };
                match scene.surfaces[scene.surface_of[hit.triangle as usize] as usize] {
                    Surface::Opaque { .. } => {
                        out.depth_raw = match profile {
                            DepthProfile::Ideal => gt as f32,
                            DepthProfile::L515 if gt <= MAX_RANGE_M => noisy(gt, &mut rng) as f32,
                            DepthProfile::L515 => 0.0,
                        };
                    }
                    Surface::Glass {
                        instance, category, ..
                    } => {
                        out.instance = instance;
                        out.category = category;
                        out.transparent = true;
                        out.depth_raw = match profile {
                            DepthProfile::Ideal => gt as f32,
                            DepthProfile::L515 => {
                                let cos_i = (-ray.direction.dot(facing)).clamp(0.0, 1.0) as f64;
                                if rng.uniform() < L515_SPECULAR_PEAK * cos_i.powi(8) {
                                    noisy(gt, &mut rng) as f32
                                } else if rng.uniform() < L515_PASS_THROUGH {
                                    scene
                                        .first_opaque(&ray, hit.t + EPS, &mut rays)
                                        .map(|t| noisy(z_of(t), &mut rng))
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

    // Flying pixels: blends across depth edges.
    let mut depth_raw: Vec<f32> = pixels.iter().map(|p| p.depth_raw).collect();
    if profile == DepthProfile::L515 {
        let gt: Vec<f32> = pixels.iter().map(|p| p.depth_gt).collect();
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                if depth_raw[i] == 0.0 || gt[i] == 0.0 {
                    continue;
                }
                let neighbour = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                    .into_iter()
                    .filter_map(|(du, dv)| {
                        let (nu, nv) = (u as i64 + du, v as i64 + dv);
                        (nu >= 0 && nv >= 0 && (nu as usize) < w && (nv as usize) < h)
                            .then(|| gt[nv as usize * w + nu as usize])
                    })
                    .filter(|&z| z > 0.0 && (z - gt[i]).abs() as f64 > FLYING_PIXEL_JUMP_M)
                    .fold(None, |best: Option<f32>, z| {
                        Some(best.map_or(z, |b| b.max(z)))
                    });
                if let Some(far) = neighbour {
                    let mut rng = PixelRng::new(seed ^ 0xf1_f1, i as u64);
                    if rng.uniform() < FLYING_PIXEL_PROBABILITY {
                        let a = rng.uniform() as f32;
                        depth_raw[i] = a * depth_raw[i] + (1.0 - a) * far;
                    }
                }
            }
        }
    }

    let instance: Vec<u16> = pixels.iter().map(|p| p.instance).collect();
    let objects = scene
        .objects
        .iter()
        .map(|info| {
            let mut bbox: Option<[u32; 4]> = None;
            let mut count = 0;
            for (i, &id) in instance.iter().enumerate() {
                if id == info.id {
                    count += 1;
                    let (u, v) = ((i % w) as u32, (i / w) as u32);
                    bbox = Some(match bbox {
                        None => [u, v, u, v],
                        Some([a, b, c, d]) => [a.min(u), b.min(v), c.max(u), d.max(v)],
                    });
                }
            }
            FrameObject {
                info: info.clone(),
                camera_from_object: world_from_camera.inverse() * info.world_from_object,
                bbox_px: bbox,
                pixels: count,
            }
        })
        .collect();
    Ok(Frame {
        camera: *camera,
        world_from_camera: *world_from_camera,
        rgb: pixels.iter().map(|p| p.rgb).collect(),
        depth_raw,
        depth_gt: pixels.iter().map(|p| p.depth_gt).collect(),
        instance,
        category: pixels.iter().map(|p| p.category).collect(),
        normal: pixels.iter().map(|p| p.normal).collect(),
        transparent: pixels.iter().map(|p| p.transparent).collect(),
        objects,
        rays_cast,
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
