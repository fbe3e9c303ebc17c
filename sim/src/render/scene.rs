//! The triangle scene a frame is rendered from: world geometry, materials and lighting.

use nalgebra::{Isometry3, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::Vector as Vec3;
use urdf_rs::Geometry;

use super::bvh::Bvh;
use crate::objects::Category;
use crate::{SimError, SimWorld};

/// A procedural texture on an opaque surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Texture {
    /// Uniform colour.
    Plain,
    /// Wood grain: stripes along x with a wavy distortion.
    Wood,
    /// A checkerboard of the given square size, m.
    Checker(f32),
    /// Value noise of the given feature size, m.
    Noise(f32),
}

/// What a triangle is made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Surface {
    /// Diffuse + specular.
    Opaque {
        /// Linear RGB albedo.
        albedo: [f32; 3],
        /// Texture modulating the albedo.
        texture: Texture,
        /// Specular strength.
        specular: f32,
    },
    /// A transparent object.
    Glass {
        /// Index of refraction.
        ior: f32,
        /// Transmission tint per surface crossing.
        tint: [f32; 3],
        /// Instance id (1-based, as in the masks).
        instance: u16,
        /// Category id (1-based).
        category: u8,
    },
}

/// A point light.
#[derive(Clone, Copy, Debug)]
pub struct Light {
    /// Position, world frame, m.
    pub position: Vec3,
    /// Intensity (1 = nominal).
    pub intensity: f32,
}

/// One object of the frame, as ground truth.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ObjectInfo {
    /// Instance id in the masks (1-based).
    pub id: u16,
    /// Instance name.
    pub instance: String,
    /// Category.
    pub category: Category,
    /// Pose of the canonical frame in the world.
    #[serde(skip)]
    pub world_from_object: Isometry3<f64>,
    /// 3D scale `[x, y, z]`, m.
    pub size_m: [f64; 3],
}

/// The scene: a BVH over all triangles with their normals and surfaces, and the light.
pub struct RenderScene {
    pub(super) bvh: Bvh,
    /// Every triangle's vertices, world frame, in input order.
    pub(super) triangles: Vec<[Vec3; 3]>,
    pub(super) normals: Vec<Vec3>,
    pub(super) surface_of: Vec<u16>,
    pub(super) surfaces: Vec<Surface>,
    pub(super) light: Light,
    /// Objects in instance-id order.
    pub objects: Vec<ObjectInfo>,
    /// The seed of the table's texture, the light and the tint.
    look_seed: u64,
}

/// The world's geometry at one moment, gathered for a [`RenderScene`].
struct Gathered {
    builder: Builder,
    light: Light,
    objects: Vec<ObjectInfo>,
}

/// Seeded appearance randomisation.
#[derive(Clone, Debug)]
struct Look {
    table_texture: Texture,
    table_albedo: [f32; 3],
    light: Light,
    tint_strength: f32,
}

fn look(seed: u64, table_top_z: f32) -> Look {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6c6f_6f6b);
    let table_texture = match rng.random_range(0..3) {
        0 => Texture::Wood,
        1 => Texture::Checker(rng.random_range(0.03..0.08)),
        _ => Texture::Noise(rng.random_range(0.01..0.04)),
    };
    let table_albedo = [
        rng.random_range(0.35..0.8),
        rng.random_range(0.25..0.6),
        rng.random_range(0.15..0.5),
    ];
    let light = Light {
        position: Vec3::new(
            rng.random_range(0.2..1.2),
            rng.random_range(-1.0..1.0),
            table_top_z + rng.random_range(1.0..1.8),
        ),
        intensity: rng.random_range(0.8..1.2),
    };
    Look {
        table_texture,
        table_albedo,
        light,
        tint_strength: rng.random_range(0.5..1.5),
    }
}

/// Largest side of a tile when large faces are cut up, m.
const MAX_TILE_M: f32 = 0.2;

/// Accumulates triangles with their surfaces.
#[derive(Default)]
struct Builder {
    triangles: Vec<[Vec3; 3]>,
    surface_of: Vec<u16>,
    surfaces: Vec<Surface>,
}

fn v(p: &Point3<f64>) -> Vec3 {
    Vec3::new(p.x as f32, p.y as f32, p.z as f32)
}

impl Builder {
    fn surface(&mut self, surface: Surface) -> u16 {
        self.surfaces.push(surface);
        (self.surfaces.len() - 1) as u16
    }

    fn push(&mut self, tri: [Vec3; 3], surface: u16) {
        self.triangles.push(tri);
        self.surface_of.push(surface);
    }

    /// An axis-aligned box in the frame `world_from_box`, centred there, outward triangles.
    fn cuboid(&mut self, world_from_box: &Isometry3<f64>, half: [f64; 3], surface: u16) {
        let c = |sx: f64, sy: f64, sz: f64| {
            v(&(world_from_box * Point3::new(sx * half[0], sy * half[1], sz * half[2])))
        };
        // Faces as (corner list counter-clockwise seen from outside).
        let faces = [
            [
                c(1., -1., -1.),
                c(1., 1., -1.),
                c(1., 1., 1.),
                c(1., -1., 1.),
            ],
            [
                c(-1., 1., -1.),
                c(-1., -1., -1.),
                c(-1., -1., 1.),
                c(-1., 1., 1.),
            ],
            [
                c(1., 1., -1.),
                c(-1., 1., -1.),
                c(-1., 1., 1.),
                c(1., 1., 1.),
            ],
            [
                c(-1., -1., -1.),
                c(1., -1., -1.),
                c(1., -1., 1.),
                c(-1., -1., 1.),
            ],
            [
                c(-1., -1., 1.),
                c(1., -1., 1.),
                c(1., 1., 1.),
                c(-1., 1., 1.),
            ],
            [
                c(-1., 1., -1.),
                c(1., 1., -1.),
                c(1., -1., -1.),
                c(-1., -1., -1.),
            ],
        ];
        for f in faces {
            self.quad(f, surface);
        }
    }

    /// A planar quad (corners counter-clockwise from outside), cut into tiles of at most
    /// [`MAX_TILE_M`] so that no huge triangle spoils the BVH's bounds.
    fn quad(&mut self, f: [Vec3; 4], surface: u16) {
        self.tiled_quad(f, surface, MAX_TILE_M);
    }

    /// [`Builder::quad`] with tiles of at most `tile_m`.
    fn tiled_quad(&mut self, f: [Vec3; 4], surface: u16, tile_m: f32) {
        let (du, dv) = (f[1] - f[0], f[3] - f[0]);
        let nu = ((du.length() / tile_m).ceil() as usize).clamp(1, 64);
        let nv = ((dv.length() / tile_m).ceil() as usize).clamp(1, 64);
        let at =
            |i: usize, j: usize| f[0] + du * (i as f32 / nu as f32) + dv * (j as f32 / nv as f32);
        for i in 0..nu {
            for j in 0..nv {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                self.push([a, b, c], surface);
                self.push([a, c, d], surface);
            }
        }
    }

    /// A cylinder along the local z axis.
    fn cylinder(
        &mut self,
        world_from_cyl: &Isometry3<f64>,
        radius: f64,
        length: f64,
        surface: u16,
    ) {
        const N: usize = 24;
        let h = length / 2.0;
        let at = |k: usize, z: f64| {
            let a = std::f64::consts::TAU * (k % N) as f64 / N as f64;
            v(&(world_from_cyl * Point3::new(radius * a.cos(), radius * a.sin(), z)))
        };
        let top = v(&(world_from_cyl * Point3::new(0.0, 0.0, h)));
        let bottom = v(&(world_from_cyl * Point3::new(0.0, 0.0, -h)));
        for k in 0..N {
            self.push([at(k, -h), at(k + 1, -h), at(k + 1, h)], surface);
            self.push([at(k, -h), at(k + 1, h), at(k, h)], surface);
            self.push([top, at(k, h), at(k + 1, h)], surface);
            self.push([bottom, at(k + 1, -h), at(k, -h)], surface);
        }
    }

    fn geometry(&mut self, world_from_geom: &Isometry3<f64>, geometry: &Geometry, surface: u16) {
        match geometry {
            Geometry::Box { size } => {
                let [x, y, z] = size.0;
                self.cuboid(world_from_geom, [x / 2.0, y / 2.0, z / 2.0], surface);
            }
            Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                self.cylinder(world_from_geom, *radius, *length, surface);
            }
            Geometry::Sphere { radius } => {
                self.cylinder(world_from_geom, *radius, 2.0 * radius, surface);
            }
            // Mesh visuals are not rendered (clearbench's Fetch is built from primitives).
            Geometry::Mesh { .. } => {}
        }
    }
}

fn urdf_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

/// One `<visual>` of a URDF link: its pose in the link, geometry and colour.
struct LinkVisual<'a> {
    link: &'a str,
    link_from_visual: Isometry3<f64>,
    geometry: &'a Geometry,
    albedo: [f32; 3],
}

/// Every visual of `doc`'s links, coloured by its own material or the named one of the
/// robot's materials, grey otherwise.
fn link_visuals(doc: &clearbench_robot::UrdfDocument) -> Vec<LinkVisual<'_>> {
    let colours: std::collections::HashMap<&str, [f32; 3]> = doc
        .robot
        .materials
        .iter()
        .filter_map(|m| {
            let [r, g, b, _] = m.color.as_ref()?.rgba.0;
            Some((m.name.as_str(), [r as f32, g as f32, b as f32]))
        })
        .collect();
    let mut visuals = Vec::new();
    for link in &doc.robot.links {
        for visual in &link.visual {
            let albedo = visual
                .material
                .as_ref()
                .and_then(|m| {
                    m.color
                        .as_ref()
                        .map(|c| [c.rgba.0[0] as f32, c.rgba.0[1] as f32, c.rgba.0[2] as f32])
                        .or_else(|| colours.get(m.name.as_str()).copied())
                })
                .unwrap_or([0.6, 0.6, 0.6]);
            visuals.push(LinkVisual {
                link: &link.name,
                link_from_visual: urdf_pose(&visual.origin),
                geometry: &visual.geometry,
                albedo,
            });
        }
    }
    visuals
}

/// The visual geometry of one robot link in the link's frame, as the renderer sees it: for
/// viewers and logs.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkMesh {
    /// The link.
    pub link: String,
    /// Vertex positions in the link frame, m.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as vertex indices, counter-clockwise from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Linear RGB colour.
    pub albedo: [f32; 3],
}

/// One [`LinkMesh`] per visual of `doc`'s links (primitives tessellated; mesh files, which the
/// renderer skips, are skipped here too).
pub fn robot_visual_meshes(doc: &clearbench_robot::UrdfDocument) -> Vec<LinkMesh> {
    link_visuals(doc)
        .into_iter()
        .filter_map(|visual| {
            let mut b = Builder::default();
            b.geometry(&visual.link_from_visual, visual.geometry, 0);
            (!b.triangles.is_empty()).then(|| LinkMesh {
                link: visual.link.to_owned(),
                vertices: b
                    .triangles
                    .iter()
                    .flatten()
                    .map(|p| [p.x, p.y, p.z])
                    .collect(),
                triangles: (0..b.triangles.len() as u32)
                    .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
                    .collect(),
                albedo: visual.albedo,
            })
        })
        .collect()
}

/// Each triangle's unit normal (zero for a degenerate one), by the right-hand rule.
fn triangle_normals(triangles: &[[Vec3; 3]]) -> Vec<Vec3> {
    triangles
        .iter()
        .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero())
        .collect()
}

impl RenderScene {
    /// Collects the world's current geometry: floor, table, robot links (URDF visual
    /// primitives) and objects; `look_seed` draws the table texture, light and tint.
    pub fn from_world(world: &mut SimWorld, look_seed: u64) -> Result<Self, SimError> {
        let Gathered {
            builder: b,
            light,
            objects,
        } = Self::gather(world, look_seed)?;
        let normals = triangle_normals(&b.triangles);
        Ok(Self {
            bvh: Bvh::build(&b.triangles),
            triangles: b.triangles,
            normals,
            surface_of: b.surface_of,
            surfaces: b.surfaces,
            light,
            objects,
            look_seed,
        })
    }

    /// Moves the scene to the world's current state, as [`RenderScene::from_world`] with the
    /// same look seed would gather it, without building the BVH again: where the world holds
    /// the same bodies (the same triangles, moved), the tree is kept and its boxes refitted
    /// (`Bvh::refit`), which finds the same hits as a new tree. Otherwise it is built anew.
    pub fn update_from_world(&mut self, world: &mut SimWorld) -> Result<(), SimError> {
        let Gathered {
            builder: b,
            light,
            objects,
        } = Self::gather(world, self.look_seed)?;
        if !self.bvh.refit(&b.triangles) {
            self.bvh = Bvh::build(&b.triangles);
        }
        self.normals = triangle_normals(&b.triangles);
        self.triangles = b.triangles;
        self.surface_of = b.surface_of;
        self.surfaces = b.surfaces;
        self.light = light;
        self.objects = objects;
        Ok(())
    }

    /// The world's floor, table, robot links and objects as triangles, with their surfaces.
    fn gather(world: &mut SimWorld, look_seed: u64) -> Result<Gathered, SimError> {
        let table = world.spec().table.clone();
        let table_top = table.as_ref().map_or(0.0, |t| t.top_z()) as f32;
        let look = look(look_seed, table_top);
        let mut b = Builder::default();

        // Floor: a large checkered square at z = 0.
        let floor = b.surface(Surface::Opaque {
            albedo: [0.55, 0.55, 0.58],
            texture: Texture::Checker(0.5),
            specular: 0.05,
        });
        // Only its top face, in metre tiles: the floor is large but seen only beyond the table.
        b.tiled_quad(
            [
                Vec3::new(-6.0, -6.0, 0.0),
                Vec3::new(6.0, -6.0, 0.0),
                Vec3::new(6.0, 6.0, 0.0),
                Vec3::new(-6.0, 6.0, 0.0),
            ],
            floor,
            1.0,
        );

        if let Some(table) = &table {
            let s = b.surface(Surface::Opaque {
                albedo: look.table_albedo,
                texture: look.table_texture,
                specular: 0.15,
            });
            let [sx, sy, sz] = table.size_m;
            let [cx, cy] = table.centre_xy_m;
            b.cuboid(
                &Isometry3::translation(cx, cy, sz / 2.0),
                [sx / 2.0, sy / 2.0, sz / 2.0],
                s,
            );
        }

        if let Some((doc, _)) = world.spec().robot.clone() {
            // Visuals come link by link: one pose per link.
            let mut link_pose: Option<(&str, Isometry3<f64>)> = None;
            for visual in link_visuals(&doc) {
                let world_from_link = match link_pose {
                    Some((link, pose)) if link == visual.link => pose,
                    _ => {
                        let pose = world.link_pose(visual.link)?;
                        link_pose = Some((visual.link, pose));
                        pose
                    }
                };
                let s = b.surface(Surface::Opaque {
                    albedo: visual.albedo,
                    texture: Texture::Plain,
                    specular: 0.3,
                });
                b.geometry(
                    &(world_from_link * visual.link_from_visual),
                    visual.geometry,
                    s,
                );
            }
        }

        let mut objects = Vec::new();
        let models: Vec<_> = world.objects().values().cloned().collect();
        for (k, model) in models.iter().enumerate() {
            let id = (k + 1) as u16;
            let pose = world.body_pose(&model.spec.name)?;
            let t = model.spec.tint;
            let strength = look.tint_strength as f64;
            let tint = t.map(|c| (1.0 - (1.0 - c) * strength).clamp(0.0, 1.0) as f32);
            let s = b.surface(Surface::Glass {
                ior: model.spec.material.ior() as f32,
                tint,
                instance: id,
                category: model.spec.category.id(),
            });
            for tri in &model.mesh.triangles {
                let p = tri.map(|i| {
                    let q = model.mesh.vertices[i as usize];
                    v(&(pose * Point3::new(q[0] as f64, q[1] as f64, q[2] as f64)))
                });
                b.push(p, s);
            }
            objects.push(ObjectInfo {
                id,
                instance: model.spec.name.clone(),
                category: model.spec.category,
                world_from_object: pose,
                size_m: model.size(),
            });
        }

        Ok(Gathered {
            builder: b,
            light: look.light,
            objects,
        })
    }

    /// Whether triangle `triangle` is glass.
    pub(super) fn is_glass(&self, triangle: u32) -> bool {
        matches!(
            self.surfaces[self.surface_of[triangle as usize] as usize],
            Surface::Glass { .. }
        )
    }

    /// BVH statistics `(nodes, leaves, largest leaf, mean leaf size)`.
    pub fn bvh_stats(&self) -> (usize, usize, usize, f64) {
        self.bvh.stats()
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.bvh.len()
    }
}
