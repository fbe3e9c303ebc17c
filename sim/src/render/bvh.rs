//! A bounding volume hierarchy over triangles for ray casting.
//!
//! The build is a binned SAH over all three axes into a binary tree, which is then collapsed
//! into an 8-wide tree: each node holds the boxes of its eight children side by side, and
//! leaves hold triangles packed four at a time. One ray step therefore tests eight boxes or
//! four triangles with the same instructions (the layouts of Embree's BVH8 and its
//! triangle packets). Boxes are tested with AVX where the processor has it (checked at run
//! time), else as two `wide::f32x4` halves; triangles with `wide::f32x4`. Both box tests do
//! the same arithmetic lane by lane, so they find the same hits.

#[cfg(target_arch = "x86_64")]
use pulp::x86::V3;
use rapier3d::math::Vector as Vec3;
use wide::f32x4;

mod build;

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

/// Lanes of one triangle packet.
const W: usize = 4;
type Lanes = [f32; W];
/// Children of one node.
const NODE_W: usize = 8;

/// Eight children's boxes, by bound (`0` min, `1` max) and axis, and their references.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node {
    bounds: [[[f32; NODE_W]; 3]; 2],
    child: [u32; NODE_W],
}

impl Node {
    /// A node whose slots hold nothing: their boxes are inverted, so no ray enters them.
    const EMPTY: Self = Self {
        bounds: [[[f32::MAX; NODE_W]; 3], [[f32::MIN; NODE_W]; 3]],
        child: [EMPTY; NODE_W],
    };
}

/// How far every box reaches beyond what it bounds, m. The slab test's rounding can put a
/// box's entry distance past a hit on a triangle in its face; the box is then culled and the
/// hit lost, and which hits are lost depends on the tree's shape. 10 µm covers that
/// rounding anywhere in a scene of tens of metres, so a refitted tree and a new one find the
/// same hits.
const BOX_PAD_M: f32 = 1e-5;

/// Child slot holding nothing.
const EMPTY: u32 = u32::MAX;
/// Leaf flag of a child reference; the low [`PACKET_BITS`] hold the packet count and the
/// rest the first packet.
const LEAF: u32 = 1 << 31;
const PACKET_BITS: u32 = 3;

/// Four triangles prepared for Möller–Trumbore intersection, by axis. Unused lanes are all
/// zero: their determinant is 0 and they never hit.
#[derive(Clone, Copy, Debug, Default)]
struct Tri4 {
    v0: [f32x4; 3],
    e1: [f32x4; 3],
    e2: [f32x4; 3],
}

/// A BVH over a triangle soup. Triangle indices in hits refer to the input order.
pub struct Bvh {
    nodes: Vec<Node>,
    /// AVX, where the processor has it, for the box tests.
    #[cfg(target_arch = "x86_64")]
    avx: Option<V3>,
    packets: Vec<Tri4>,
    /// Input index of each packet lane, [`EMPTY`] for unused lanes.
    order: Vec<u32>,
    triangles: usize,
    leaves: usize,
}

impl Bvh {
    /// `(nodes, leaves, largest leaf, mean triangles per leaf)`, for diagnostics.
    pub fn stats(&self) -> (usize, usize, usize, f64) {
        let mut largest = 0;
        for node in &self.nodes {
            for &c in &node.child {
                if c != EMPTY && c & LEAF != 0 {
                    let (start, n) = leaf_range(c);
                    let filled = self.order[start * W..(start + n) * W]
                        .iter()
                        .filter(|&&i| i != EMPTY)
                        .count();
                    largest = largest.max(filled);
                }
            }
        }
        let mean = self.triangles as f64 / self.leaves.max(1) as f64;
        (self.nodes.len(), self.leaves, largest, mean)
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles
    }

    /// Whether the hierarchy holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles == 0
    }

    /// The closest hit with `t` in `(t_min, t_max)`; of hits at the same distance, the one on
    /// the lowest triangle index.
    pub fn cast(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        self.cast_filtered(ray, t_min, t_max, |_| true)
    }

    /// The closest hit with `t` in `(t_min, t_max)` on a triangle that `accept` takes
    /// (given its input index); other triangles are passed through.
    pub fn cast_filtered(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        accept: impl Fn(u32) -> bool,
    ) -> Option<Hit> {
        self.cast_with(ray, t_min, t_max, accept, &mut TraversalStack::default())
    }

    /// [`Bvh::cast_filtered`] on the caller's traversal stack, which a loop over many rays
    /// reuses instead of allocating one per ray.
    pub fn cast_with(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        accept: impl Fn(u32) -> bool,
        stack: &mut TraversalStack,
    ) -> Option<Hit> {
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = self.avx {
            // The traversal, inlined into a function compiled with AVX.
            return simd.vectorize(
                #[inline(always)]
                || self.traverse(ray, t_min, t_max, accept, stack, simd),
            );
        }
        self.traverse(ray, t_min, t_max, accept, stack, Halves)
    }

    /// The closest-hit traversal, with the box test `boxes`.
    #[inline(always)]
    fn traverse(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        accept: impl Fn(u32) -> bool,
        stack: &mut TraversalStack,
        boxes: impl BoxTest,
    ) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let stack = &mut stack.0;
        stack.clear();
        let r = RayLanes::new(ray);
        let mut best: Option<Hit> = None;
        let mut t_best = t_max;
        // Children still to visit, farthest first, with their entry distances: one whose box
        // starts beyond the best hit so far is dropped when popped.
        let mut reference = 0u32;
        loop {
            if reference & LEAF != 0 {
                let (start, n) = leaf_range(reference);
                for p in start..start + n {
                    // Hits at the best distance too: of two triangles hit at the same
                    // distance (a ray through their shared edge) the lower index wins, so
                    // the hit does not depend on the order the tree is visited in.
                    let (mut mask, ts) = r.triangles(&self.packets[p], t_min, t_best.next_up());
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        let triangle = self.order[p * W + lane];
                        let nearer = ts[lane] < t_best
                            || best.is_some_and(|b| ts[lane] == b.t && triangle < b.triangle);
                        if nearer && accept(triangle) {
                            t_best = ts[lane];
                            best = Some(Hit {
                                t: t_best,
                                triangle,
                            });
                        }
                    }
                }
            } else {
                let node = &self.nodes[reference as usize];
                let (mut mask, entry) = boxes.enters(&r, node, t_min, t_best.next_up());
                if mask != 0 {
                    // One child: go straight in. More: the nearest now, the rest on the stack
                    // in order.
                    let first = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    if mask == 0 {
                        reference = node.child[first];
                        continue;
                    }
                    let base = stack.len();
                    stack.push((node.child[first], entry[first]));
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        let item = (node.child[lane], entry[lane]);
                        stack.push(item);
                        let mut k = stack.len() - 1;
                        while k > base && stack[k - 1].1 < item.1 {
                            stack[k] = stack[k - 1];
                            k -= 1;
                        }
                        stack[k] = item;
                    }
                    if let Some((nearest, _)) = stack.pop() {
                        reference = nearest;
                        continue;
                    }
                }
            }
            // Next still-useful entry from the stack.
            loop {
                match stack.pop() {
                    Some((next, t_entry)) if t_entry <= t_best => {
                        reference = next;
                        break;
                    }
                    Some(_) => {}
                    None => return best,
                }
            }
        }
    }

    /// Visits every hit with `t` in `(t_min, t_max)`, in no particular order, until `visit`
    /// (given the triangle's input index and `t`) returns `true`; returns whether it did.
    pub fn any_hit(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mut visit: impl FnMut(u32, f32) -> bool,
    ) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let r = RayLanes::new(ray);
        let mut stack = vec![0u32];
        while let Some(reference) = stack.pop() {
            if reference & LEAF != 0 {
                let (start, n) = leaf_range(reference);
                for p in start..start + n {
                    let (mut mask, ts) = r.triangles(&self.packets[p], t_min, t_max);
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        if visit(self.order[p * W + lane], ts[lane]) {
                            return true;
                        }
                    }
                }
                continue;
            }
            let node = &self.nodes[reference as usize];
            let (mut mask, _) = Halves.enters(&r, node, t_min, t_max);
            while mask != 0 {
                stack.push(node.child[mask.trailing_zeros() as usize]);
                mask &= mask - 1;
            }
        }
        false
    }
}

/// Working space of closest-hit traversals: children still to visit with their entry
/// distances. Reused across rays, it stops allocating once it has grown to the tree's needs.
#[derive(Clone, Debug, Default)]
pub struct TraversalStack(Vec<(u32, f32)>);

fn leaf_range(reference: u32) -> (usize, usize) {
    let bits = reference & !LEAF;
    (
        (bits >> PACKET_BITS) as usize,
        (bits & ((1 << PACKET_BITS) - 1)) as usize,
    )
}

fn set_lane(lanes: &mut f32x4, lane: usize, value: f32) {
    let mut array = lanes.to_array();
    array[lane] = value;
    *lanes = f32x4::new(array);
}

/// A ray prepared for lane tests: origin, direction and inverse direction (no zero
/// components) in every lane, and which bound is near on each axis.
struct RayLanes {
    origin: [f32x4; 3],
    direction: [f32x4; 3],
    inverse: [f32x4; 3],
    near: [usize; 3],
    /// The origin and inverse direction as scalars.
    o: [f32; 3],
    inv: [f32; 3],
}

impl RayLanes {
    fn new(ray: &Ray) -> Self {
        let o = [ray.origin.x, ray.origin.y, ray.origin.z];
        let d = [ray.direction.x, ray.direction.y, ray.direction.z];
        // A zero component would make `0 · ∞` in the slab test.
        let inverse = d.map(|c| {
            1.0 / if c.abs() < 1e-12 {
                1e-12f32.copysign(c)
            } else {
                c
            }
        });
        Self {
            origin: o.map(f32x4::splat),
            direction: d.map(f32x4::splat),
            inverse: inverse.map(f32x4::splat),
            near: inverse.map(|c| usize::from(c < 0.0)),
            o,
            inv: inverse,
        }
    }

    /// Which triangles of the packet the ray hits within `(t_min, t_max)` (bit mask), and
    /// the distances.
    #[inline(always)]
    fn triangles(&self, p: &Tri4, t_min: f32, t_max: f32) -> (u32, Lanes) {
        let [dx, dy, dz] = self.direction;
        let [e1x, e1y, e1z] = p.e1;
        let [e2x, e2y, e2z] = p.e2;
        // p = d × e2
        let (px, py, pz) = (
            dy * e2z - dz * e2y,
            dz * e2x - dx * e2z,
            dx * e2y - dy * e2x,
        );
        let det = e1x * px + e1y * py + e1z * pz;
        let inv_det = f32x4::ONE / det;
        let sx = self.origin[0] - p.v0[0];
        let sy = self.origin[1] - p.v0[1];
        let sz = self.origin[2] - p.v0[2];
        let u = (sx * px + sy * py + sz * pz) * inv_det;
        // q = s × e1
        let (qx, qy, qz) = (
            sy * e1z - sz * e1y,
            sz * e1x - sx * e1z,
            sx * e1y - sy * e1x,
        );
        let v = (dx * qx + dy * qy + dz * qz) * inv_det;
        let t = (e2x * qx + e2y * qy + e2z * qz) * inv_det;
        let zero = f32x4::ZERO;
        let hit = det.abs().simd_ge(f32x4::splat(1e-12))
            & u.simd_ge(zero)
            & v.simd_ge(zero)
            & (u + v).simd_le(f32x4::ONE)
            & t.simd_gt(f32x4::splat(t_min))
            & t.simd_lt(f32x4::splat(t_max));
        (hit.to_bitmask(), t.to_array())
    }
}

/// A test of a ray against a node's eight boxes: which children it enters within
/// `(t_min, t_max)` (bit mask), and the entry distances.
trait BoxTest: Copy {
    fn enters(self, ray: &RayLanes, node: &Node, t_min: f32, t_max: f32) -> (u32, [f32; NODE_W]);
}

/// The box test as two halves of four lanes, on any processor.
#[derive(Clone, Copy)]
struct Halves;

impl BoxTest for Halves {
    #[inline(always)]
    fn enters(self, r: &RayLanes, node: &Node, t_min: f32, t_max: f32) -> (u32, [f32; NODE_W]) {
        let b = &node.bounds;
        let (mut mask, mut entry) = (0, [0.0; NODE_W]);
        for half in 0..2 {
            let lanes = |row: &[f32; NODE_W]| {
                let mut four = [0.0; 4];
                four.copy_from_slice(&row[4 * half..4 * half + 4]);
                f32x4::new(four)
            };
            let mut near = f32x4::splat(t_min);
            let mut far = f32x4::splat(t_max);
            for axis in 0..3 {
                let n = (lanes(&b[r.near[axis]][axis]) - r.origin[axis]) * r.inverse[axis];
                let f = (lanes(&b[1 - r.near[axis]][axis]) - r.origin[axis]) * r.inverse[axis];
                near = near.fast_max(n);
                far = far.fast_min(f);
            }
            mask |= near.simd_le(far).to_bitmask() << (4 * half);
            entry[4 * half..4 * half + 4].copy_from_slice(&near.to_array());
        }
        (mask, entry)
    }
}

/// The box test on all eight lanes at once with AVX: the same operations in the same order
/// as [`Halves`], so the same result.
#[cfg(target_arch = "x86_64")]
impl BoxTest for V3 {
    #[inline(always)]
    fn enters(self, r: &RayLanes, node: &Node, t_min: f32, t_max: f32) -> (u32, [f32; NODE_W]) {
        use std::arch::x86_64::{__m256, _CMP_LE_OQ};
        let avx = self.avx;
        let b = &node.bounds;
        let mut near = avx._mm256_set1_ps(t_min);
        let mut far = avx._mm256_set1_ps(t_max);
        for axis in 0..3 {
            let (o, inv) = (
                avx._mm256_set1_ps(r.o[axis]),
                avx._mm256_set1_ps(r.inv[axis]),
            );
            let lo: __m256 = pulp::cast(b[r.near[axis]][axis]);
            let hi: __m256 = pulp::cast(b[1 - r.near[axis]][axis]);
            near = avx._mm256_max_ps(near, avx._mm256_mul_ps(avx._mm256_sub_ps(lo, o), inv));
            far = avx._mm256_min_ps(far, avx._mm256_mul_ps(avx._mm256_sub_ps(hi, o), inv));
        }
        let inside = avx._mm256_cmp_ps::<_CMP_LE_OQ>(near, far);
        (avx._mm256_movemask_ps(inside) as u32, pulp::cast(near))
    }
}

#[cfg(test)]
mod tests;
