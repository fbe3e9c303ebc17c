//! A bounding volume hierarchy over triangles for ray casting (binned SAH build, single-ray
//! stack traversal, nearest child first).

use rapier3d::glamx::Vec3A;
use rapier3d::math::Vector as Vec3;

/// A ray: origin and unit direction.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Origin, m.
    pub origin: Vec3,
    /// Unit direction.
    pub direction: Vec3,
}

/// The closest hit of a ray.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Distance along the ray, m.
    pub t: f32,
    /// Index of the triangle hit.
    pub triangle: u32,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    min: Vec3A,
    max: Vec3A,
    /// Leaf: first triangle index; inner: index of the left child (right is `+ 1`).
    start: u32,
    /// Triangles in a leaf, 0 for inner nodes.
    count: u32,
}

/// A triangle prepared for Möller–Trumbore intersection.
#[derive(Clone, Copy, Debug)]
struct Tri {
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
}

/// A BVH over a triangle soup. Triangle indices in hits refer to the input order.
pub struct Bvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
    /// Input index of each stored triangle.
    order: Vec<u32>,
}

const BINS: usize = 12;
const LEAF_SIZE: usize = 4;

fn surface_area(min: Vec3, max: Vec3) -> f32 {
    let d = (max - min).max(Vec3::ZERO);
    2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
}

impl Bvh {
    /// Builds the hierarchy over `triangles` (three vertices each, world frame).
    pub fn build(triangles: &[[Vec3; 3]]) -> Self {
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let centroids: Vec<Vec3> = triangles
            .iter()
            .map(|t| (t[0] + t[1] + t[2]) / 3.0)
            .collect();
        let bounds: Vec<(Vec3, Vec3)> = triangles
            .iter()
            .map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])))
            .collect();
        let mut nodes = vec![Node {
            min: Vec3A::ZERO,
            max: Vec3A::ZERO,
            start: 0,
            count: triangles.len() as u32,
        }];
        // Iterative build: (node index, first, count).
        let mut stack = vec![(0usize, 0usize, triangles.len())];
        while let Some((node, first, count)) = stack.pop() {
            let items = &order[first..first + count];
            let (mut min, mut max) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            let (mut cmin, mut cmax) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            for &i in items {
                let (lo, hi) = bounds[i as usize];
                min = min.min(lo);
                max = max.max(hi);
                cmin = cmin.min(centroids[i as usize]);
                cmax = cmax.max(centroids[i as usize]);
            }
            nodes[node].min = min.into();
            nodes[node].max = max.into();
            nodes[node].start = first as u32;
            nodes[node].count = count as u32;
            if count <= LEAF_SIZE {
                continue;
            }
            // Binned SAH over the longest centroid axis.
            let extent = cmax - cmin;
            let axis = if extent.x >= extent.y && extent.x >= extent.z {
                0
            } else if extent.y >= extent.z {
                1
            } else {
                2
            };
            if extent[axis] <= 1e-9 {
                continue;
            }
            let scale = BINS as f32 / extent[axis];
            let bin_of = |i: u32| {
                (((centroids[i as usize][axis] - cmin[axis]) * scale) as usize).min(BINS - 1)
            };
            let mut bin_count = [0usize; BINS];
            let mut bin_bounds = [(Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)); BINS];
            for &i in items {
                let b = bin_of(i);
                bin_count[b] += 1;
                let (lo, hi) = bounds[i as usize];
                bin_bounds[b].0 = bin_bounds[b].0.min(lo);
                bin_bounds[b].1 = bin_bounds[b].1.max(hi);
            }
            let mut best = (f32::MAX, 0usize);
            for split in 1..BINS {
                let (mut lmin, mut lmax, mut lc) =
                    (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN), 0);
                for b in 0..split {
                    lmin = lmin.min(bin_bounds[b].0);
                    lmax = lmax.max(bin_bounds[b].1);
                    lc += bin_count[b];
                }
                let (mut rmin, mut rmax, mut rc) =
                    (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN), 0);
                for b in split..BINS {
                    rmin = rmin.min(bin_bounds[b].0);
                    rmax = rmax.max(bin_bounds[b].1);
                    rc += bin_count[b];
                }
                if lc == 0 || rc == 0 {
                    continue;
                }
                let cost =
                    lc as f32 * surface_area(lmin, lmax) + rc as f32 * surface_area(rmin, rmax);
                if cost < best.0 {
                    best = (cost, split);
                }
            }
            if best.1 == 0 {
                continue;
            }
            let leaf_cost = count as f32 * surface_area(min, max);
            if best.0 >= leaf_cost && count <= 16 {
                continue;
            }
            // Partition in place by bin.
            let slice = &mut order[first..first + count];
            let mut left = 0;
            for k in 0..slice.len() {
                if bin_of(slice[k]) < best.1 {
                    slice.swap(k, left);
                    left += 1;
                }
            }
            let left_child = nodes.len();
            nodes.push(nodes[node]);
            nodes.push(nodes[node]);
            nodes[node].start = left_child as u32;
            nodes[node].count = 0;
            stack.push((left_child, first, left));
            stack.push((left_child + 1, first + left, count - left));
        }
        let tris = order
            .iter()
            .map(|&i| {
                let t = &triangles[i as usize];
                Tri {
                    v0: t[0].into(),
                    e1: (t[1] - t[0]).into(),
                    e2: (t[2] - t[0]).into(),
                }
            })
            .collect();
        Self { nodes, tris, order }
    }

    /// `(nodes, leaves, largest leaf, mean triangles per leaf)`, for diagnostics.
    pub fn stats(&self) -> (usize, usize, usize, f64) {
        let leaves: Vec<u32> = self
            .nodes
            .iter()
            .filter(|n| n.count > 0)
            .map(|n| n.count)
            .collect();
        let max = leaves.iter().copied().max().unwrap_or(0) as usize;
        let mean = leaves.iter().map(|&c| c as f64).sum::<f64>() / leaves.len().max(1) as f64;
        (self.nodes.len(), leaves.len(), max, mean)
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether the hierarchy holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The closest hit with `t` in `(t_min, t_max)`.
    pub fn cast(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        if self.tris.is_empty() {
            return None;
        }
        let origin = Vec3A::from(ray.origin);
        let direction = Vec3A::from(ray.direction);
        let inv = direction.recip();
        let mut best: Option<Hit> = None;
        let mut t_best = t_max;
        // (node, entry distance): a node whose box starts beyond the best hit so far is
        // skipped when popped.
        let mut stack = [(0u32, 0.0f32); 64];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (index, t_entry) = stack[sp];
            if t_entry > t_best {
                continue;
            }
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                let first = node.start as usize;
                for k in first..first + node.count as usize {
                    if let Some(t) = intersect(&self.tris[k], origin, direction, t_min, t_best) {
                        t_best = t;
                        best = Some(Hit {
                            t,
                            triangle: self.order[k],
                        });
                    }
                }
                continue;
            }
            let (l, r) = (node.start, node.start + 1);
            let tl = slab(&self.nodes[l as usize], origin, inv, t_best);
            let tr = slab(&self.nodes[r as usize], origin, inv, t_best);
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    // Push the farther child first so the nearer one is visited next.
                    let (near, far) = if a <= b {
                        ((l, a), (r, b))
                    } else {
                        ((r, b), (l, a))
                    };
                    stack[sp] = far;
                    stack[sp + 1] = near;
                    sp += 2;
                }
                (Some(a), None) => {
                    stack[sp] = (l, a);
                    sp += 1;
                }
                (None, Some(b)) => {
                    stack[sp] = (r, b);
                    sp += 1;
                }
                (None, None) => {}
            }
        }
        best
    }
}

#[inline]
fn slab(node: &Node, origin: Vec3A, inv: Vec3A, t_max: f32) -> Option<f32> {
    let t0 = (node.min - origin) * inv;
    let t1 = (node.max - origin) * inv;
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element().min(t_max);
    (near <= far).then_some(near)
}

#[inline]
fn intersect(tri: &Tri, origin: Vec3A, direction: Vec3A, t_min: f32, t_max: f32) -> Option<f32> {
    let p = direction.cross(tri.e2);
    let det = tri.e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv_det = 1.0 / det;
    let s = origin - tri.v0;
    let u = s.dot(p) * inv_det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(tri.e1);
    let v = direction.dot(q) * inv_det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = tri.e2.dot(q) * inv_det;
    (t > t_min && t < t_max).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_nearest_of_stacked_triangles() {
        let tri = |z: f32| {
            [
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(0.0, 1.0, z),
            ]
        };
        let tris: Vec<[Vec3; 3]> = (0..50).map(|k| tri(1.0 + k as f32 * 0.1)).collect();
        let bvh = Bvh::build(&tris);
        let ray = Ray {
            origin: Vec3::ZERO,
            direction: Vec3::Z,
        };
        let hit = bvh.cast(&ray, 0.0, f32::MAX).map(|h| (h.triangle, h.t));
        assert_eq!(hit.map(|h| h.0), Some(0));
        assert!((hit.map_or(0.0, |h| h.1) - 1.0).abs() < 1e-6);
        let miss = Ray {
            origin: Vec3::new(5.0, 0.0, 0.0),
            direction: Vec3::Z,
        };
        assert!(bvh.cast(&miss, 0.0, f32::MAX).is_none());
        // Starting past the first 10 layers finds the 11th.
        let hit = bvh.cast(&ray, 1.95, f32::MAX).map(|h| h.triangle);
        assert_eq!(hit, Some(10));
    }
}
