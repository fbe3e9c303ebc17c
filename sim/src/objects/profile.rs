//! Radial profiles of the object categories and the watertight meshes revolved from them.
//!
//! A profile is a closed polyline in the `(r, z)` half-plane: the outer surface from the
//! bottom centre `(0, 0)` up to the outer rim, then the inner surface from the inner rim down
//! to the inside floor centre `(0, z_floor)`. Revolving it about the z axis gives a closed
//! 2-manifold with real wall thickness and a closed bottom.

use std::f64::consts::TAU;

/// A surface of revolution described by its outer and inner radial profiles, z from 0 up.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Outer surface `(r, z)` m, from `(0, 0)` to the outer rim; z never decreases.
    pub outer: Vec<[f64; 2]>,
    /// Inner surface `(r, z)` m, from the inner rim down to `(0, z_floor)`; z never increases.
    pub inner: Vec<[f64; 2]>,
}

impl Profile {
    /// Total height, m.
    pub fn height(&self) -> f64 {
        self.outer.last().map_or(0.0, |p| p[1])
    }

    /// Height of the inside floor above the bottom, m.
    pub fn floor_z(&self) -> f64 {
        self.inner.last().map_or(0.0, |p| p[1])
    }

    /// Largest outer radius, m.
    pub fn max_radius(&self) -> f64 {
        self.outer.iter().map(|p| p[0]).fold(0.0, f64::max)
    }

    /// Outer radius at height `z` (linear between profile points), m.
    pub fn outer_radius_at(&self, z: f64) -> f64 {
        radius_at(&self.outer, z)
    }

    /// Inner radius at height `z` above the floor, m.
    pub fn inner_radius_at(&self, z: f64) -> f64 {
        let ascending: Vec<[f64; 2]> = self.inner.iter().rev().copied().collect();
        radius_at(&ascending, z)
    }

    /// Enclosed interior volume below the rim (the liquid capacity), m³.
    pub fn capacity(&self) -> f64 {
        // Frustum slices between consecutive inner points.
        self.inner
            .windows(2)
            .map(|w| {
                let ([r1, z1], [r0, z0]) = (w[0], w[1]);
                std::f64::consts::PI * (z1 - z0) * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0
            })
            .sum()
    }
}

/// Radius at height `z` along a profile whose z never decreases; the largest radius among
/// points at exactly that height.
fn radius_at(points: &[[f64; 2]], z: f64) -> f64 {
    let mut best: Option<f64> = None;
    for w in points.windows(2) {
        let ([r0, z0], [r1, z1]) = (w[0], w[1]);
        if z < z0.min(z1) || z > z0.max(z1) {
            continue;
        }
        let r = if (z1 - z0).abs() < 1e-12 {
            r0.max(r1)
        } else {
            r0 + (r1 - r0) * (z - z0) / (z1 - z0)
        };
        best = Some(best.map_or(r, |b: f64| b.max(r)));
    }
    best.unwrap_or(0.0)
}

/// A triangle mesh: vertices in metres and counter-clockwise (outward) triangles.
#[derive(Clone, Debug, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions, m.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as vertex indices, outward-facing by the right-hand rule.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Enclosed volume by the divergence theorem (positive for outward triangles), m³.
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize].map(f64::from));
                let cross = [
                    b[1] * c[2] - b[2] * c[1],
                    b[2] * c[0] - b[0] * c[2],
                    b[0] * c[1] - b[1] * c[0],
                ];
                (a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]) / 6.0
            })
            .sum()
    }

    /// Whether every edge is shared by exactly two triangles with opposite orientation.
    pub fn is_watertight(&self) -> bool {
        let mut edges = std::collections::BTreeMap::<(u32, u32), i32>::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if a == b {
                    return false;
                }
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += if a < b { 1 } else { -1 };
            }
        }
        let mut count = std::collections::BTreeMap::<(u32, u32), u32>::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        edges.values().all(|&v| v == 0) && count.values().all(|&c| c == 2)
    }

    /// Little-endian bytes of vertices then triangles, for byte-level comparisons.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(self.vertices.len() * 12 + self.triangles.len() * 12);
        for v in &self.vertices {
            v.iter()
                .for_each(|x| bytes.extend_from_slice(&x.to_le_bytes()));
        }
        for t in &self.triangles {
            t.iter()
                .for_each(|i| bytes.extend_from_slice(&i.to_le_bytes()));
        }
        bytes
    }

    /// The mesh as Wavefront OBJ text.
    pub fn to_obj(&self) -> String {
        let mut obj = String::new();
        for v in &self.vertices {
            obj.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
        }
        for t in &self.triangles {
            obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        obj
    }
}

/// Revolves `profile` about z with `segments` angular steps, shifted by `z_offset` m.
///
/// Profile points on the axis (`r = 0`) become single pole vertices, so the mesh is closed.
pub fn revolve(profile: &Profile, segments: usize, z_offset: f64) -> TriangleMesh {
    let ring: Vec<[f64; 2]> = profile
        .outer
        .iter()
        .chain(&profile.inner)
        .copied()
        .collect();
    let mut vertices = Vec::new();
    // First vertex index of each profile point: a pole has one vertex, a ring `segments`.
    let mut first = Vec::with_capacity(ring.len());
    let is_pole = |p: &[f64; 2]| p[0] <= 1e-12;
    for p in &ring {
        first.push(vertices.len() as u32);
        if is_pole(p) {
            vertices.push([0.0, 0.0, (p[1] + z_offset) as f32]);
        } else {
            for s in 0..segments {
                let angle = TAU * s as f64 / segments as f64;
                vertices.push([
                    (p[0] * angle.cos()) as f32,
                    (p[0] * angle.sin()) as f32,
                    (p[1] + z_offset) as f32,
                ]);
            }
        }
    }
    let n = segments as u32;
    let mut triangles = Vec::new();
    for i in 0..ring.len() - 1 {
        let (a, b) = (&ring[i], &ring[i + 1]);
        let (fa, fb) = (first[i], first[i + 1]);
        for s in 0..n {
            let s1 = (s + 1) % n;
            // Walking the closed profile outer-then-inner, the solid lies on the left of the
            // profile direction; these windings make the normals point out of the solid.
            match (is_pole(a), is_pole(b)) {
                (true, true) => {}
                (true, false) => triangles.push([fa, fb + s1, fb + s]),
                (false, true) => triangles.push([fa + s, fa + s1, fb]),
                (false, false) => {
                    triangles.push([fa + s, fa + s1, fb + s1]);
                    triangles.push([fa + s, fb + s1, fb + s]);
                }
            }
        }
    }
    TriangleMesh {
        vertices,
        triangles,
    }
}

/// Samples `f(u)` for `u` in `[0, 1]` at `n + 1` points.
pub(crate) fn sample(n: usize, f: impl Fn(f64) -> [f64; 2]) -> Vec<[f64; 2]> {
    (0..=n).map(|k| f(k as f64 / n as f64)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tube() -> Profile {
        // A straight cup: outer radius 4 cm, wall 3 mm, 1 cm bottom, 10 cm tall.
        Profile {
            outer: vec![[0.0, 0.0], [0.04, 0.0], [0.04, 0.1]],
            inner: vec![[0.037, 0.1], [0.037, 0.01], [0.0, 0.01]],
        }
    }

    #[test]
    fn revolved_mesh_is_closed_outward_and_has_the_right_volume() {
        let mesh = revolve(&tube(), 96, 0.0);
        assert!(mesh.is_watertight());
        let pi = std::f64::consts::PI;
        let exact = pi * 0.04f64.powi(2) * 0.1 - pi * 0.037f64.powi(2) * 0.09;
        let v = mesh.volume();
        // A 96-gon underestimates a circle's area by about 0.07 %.
        assert!(
            v > 0.0 && (v - exact).abs() / exact < 2e-3,
            "{v} vs {exact}"
        );
        let capacity = tube().capacity();
        assert!((capacity - pi * 0.037f64.powi(2) * 0.09).abs() < 1e-12);
    }

    #[test]
    fn radius_lookups_interpolate() {
        let p = tube();
        assert!((p.outer_radius_at(0.05) - 0.04).abs() < 1e-12);
        assert!((p.inner_radius_at(0.05) - 0.037).abs() < 1e-12);
        assert!((p.floor_z() - 0.01).abs() < 1e-12);
    }
}
