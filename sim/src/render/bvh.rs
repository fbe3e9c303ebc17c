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

const BINS: usize = 16;
/// Largest binary leaf, triangles (at most `2^PACKET_BITS - 1` packets).
const MAX_LEAF: usize = 16;
/// SAH cost of one box step relative to one packet test.
const TRAVERSAL_COST: f32 = 0.5;
/// Deeper than this the binary build splits at the median, which bounds the tree's depth and
/// so the traversal stack.
const SAH_DEPTH: usize = 48;

fn surface_area(min: Vec3, max: Vec3) -> f32 {
    let d = (max - min).max(Vec3::ZERO);
    2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
}

fn packets_of(count: usize) -> f32 {
    count.div_ceil(W) as f32
}

/// A node of the binary build tree.
struct BuildNode {
    min: Vec3,
    max: Vec3,
    /// Leaf: `(first, count)` in the build order; inner: children.
    kind: BuildKind,
}

enum BuildKind {
    Leaf(usize, usize),
    Inner(usize, usize),
}

/// Binary SAH builder state.
struct Builder<'a> {
    bounds: &'a [(Vec3, Vec3)],
    centroids: &'a [Vec3],
    order: Vec<u32>,
    nodes: Vec<BuildNode>,
}

impl Builder<'_> {
    fn build(&mut self, first: usize, count: usize, depth: usize) -> usize {
        let (mut min, mut max) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        let (mut cmin, mut cmax) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for &i in &self.order[first..first + count] {
            let (lo, hi) = self.bounds[i as usize];
            min = min.min(lo);
            max = max.max(hi);
            cmin = cmin.min(self.centroids[i as usize]);
            cmax = cmax.max(self.centroids[i as usize]);
        }
        let leaf = |nodes: &mut Vec<BuildNode>| {
            nodes.push(BuildNode {
                min,
                max,
                kind: BuildKind::Leaf(first, count),
            });
            nodes.len() - 1
        };
        if count <= W {
            return leaf(&mut self.nodes);
        }
        let left = match self.sah_split(first, count, min, max, cmin, cmax, depth) {
            Some(left) => left,
            None if count <= MAX_LEAF => return leaf(&mut self.nodes),
            // Coincident centroids or a deep tree: halve.
            None => {
                let axis = (cmax - cmin).max_position();
                let slice = &mut self.order[first..first + count];
                let centroids = self.centroids;
                slice.select_nth_unstable_by(count / 2, |&a, &b| {
                    centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
                });
                count / 2
            }
        };
        let l = self.build(first, left, depth + 1);
        let r = self.build(first + left, count - left, depth + 1);
        self.nodes.push(BuildNode {
            min,
            max,
            kind: BuildKind::Inner(l, r),
        });
        self.nodes.len() - 1
    }

    /// Partitions by the cheapest binned SAH split over the three axes and returns the left
    /// count, or `None` when a leaf is cheaper (and allowed) or nothing separates.
    #[allow(clippy::too_many_arguments, reason = "the node's bounds, passed once")]
    fn sah_split(
        &mut self,
        first: usize,
        count: usize,
        min: Vec3,
        max: Vec3,
        cmin: Vec3,
        cmax: Vec3,
        depth: usize,
    ) -> Option<usize> {
        if depth >= SAH_DEPTH {
            return None;
        }
        let extent = cmax - cmin;
        let mut best = (f32::MAX, 0usize, 0usize);
        for axis in 0..3 {
            if extent[axis] <= 1e-9 {
                continue;
            }
            let scale = BINS as f32 / extent[axis];
            let mut bin_count = [0usize; BINS];
            let mut bin_bounds = [(Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)); BINS];
            for &i in &self.order[first..first + count] {
                let c = self.centroids[i as usize][axis];
                let b = (((c - cmin[axis]) * scale) as usize).min(BINS - 1);
                bin_count[b] += 1;
                let (lo, hi) = self.bounds[i as usize];
                bin_bounds[b].0 = bin_bounds[b].0.min(lo);
                bin_bounds[b].1 = bin_bounds[b].1.max(hi);
            }
            // Right-to-left sweep of the right side's cost, then left-to-right.
            let mut right_cost = [0.0f32; BINS];
            let (mut rmin, mut rmax, mut rc) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN), 0);
            for b in (1..BINS).rev() {
                rmin = rmin.min(bin_bounds[b].0);
                rmax = rmax.max(bin_bounds[b].1);
                rc += bin_count[b];
                right_cost[b] = if rc == 0 {
                    f32::MAX
                } else {
                    packets_of(rc) * surface_area(rmin, rmax)
                };
            }
            let (mut lmin, mut lmax, mut lc) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN), 0);
            for split in 1..BINS {
                lmin = lmin.min(bin_bounds[split - 1].0);
                lmax = lmax.max(bin_bounds[split - 1].1);
                lc += bin_count[split - 1];
                if lc == 0 || lc == count {
                    continue;
                }
                let cost = packets_of(lc) * surface_area(lmin, lmax) + right_cost[split];
                if cost < best.0 {
                    best = (cost, axis, split);
                }
            }
        }
        if best.2 == 0 {
            return None;
        }
        let area = surface_area(min, max).max(f32::MIN_POSITIVE);
        let split_cost = TRAVERSAL_COST + best.0 / area;
        if count <= MAX_LEAF && packets_of(count) <= split_cost {
            return None;
        }
        let (axis, split) = (best.1, best.2);
        let scale = BINS as f32 / extent[axis];
        let slice = &mut self.order[first..first + count];
        let mut left = 0;
        for k in 0..slice.len() {
            let c = self.centroids[slice[k] as usize][axis];
            if ((((c - cmin[axis]) * scale) as usize).min(BINS - 1)) < split {
                slice.swap(k, left);
                left += 1;
            }
        }
        Some(left)
    }
}

impl Bvh {
    /// Builds the hierarchy over `triangles` (three vertices each, world frame).
    pub fn build(triangles: &[[Vec3; 3]]) -> Self {
        let centroids: Vec<Vec3> = triangles
            .iter()
            .map(|t| (t[0] + t[1] + t[2]) / 3.0)
            .collect();
        let bounds: Vec<(Vec3, Vec3)> = triangles
            .iter()
            .map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])))
            .collect();
        let mut bvh = Self {
            nodes: Vec::new(),
            #[cfg(target_arch = "x86_64")]
            avx: V3::try_new(),
            packets: Vec::new(),
            order: Vec::new(),
            triangles: triangles.len(),
            leaves: 0,
        };
        if triangles.is_empty() {
            return bvh;
        }
        let mut builder = Builder {
            bounds: &bounds,
            centroids: &centroids,
            order: (0..triangles.len() as u32).collect(),
            nodes: Vec::new(),
        };
        let root = builder.build(0, triangles.len(), 0);
        bvh.nodes.push(Node::EMPTY);
        bvh.fill(0, &[root], &builder, triangles);
        bvh
    }

    /// Fills node `index` with `children` of the build tree, opening the largest inner
    /// children until all eight slots are used.
    fn fill(&mut self, index: usize, children: &[usize], build: &Builder, triangles: &[[Vec3; 3]]) {
        let mut slots: Vec<usize> = children.to_vec();
        while slots.len() < NODE_W {
            let widest = slots
                .iter()
                .enumerate()
                .filter(|(_, n)| matches!(build.nodes[**n].kind, BuildKind::Inner(..)))
                .max_by(|a, b| {
                    let area = |n: usize| surface_area(build.nodes[n].min, build.nodes[n].max);
                    area(*a.1).total_cmp(&area(*b.1))
                })
                .map(|(k, _)| k);
            let Some(k) = widest else { break };
            let BuildKind::Inner(l, r) = build.nodes[slots[k]].kind else {
                break;
            };
            slots[k] = l;
            slots.push(r);
        }
        for (lane, &n) in slots.iter().enumerate() {
            let node = &build.nodes[n];
            for axis in 0..3 {
                let bounds = &mut self.nodes[index].bounds;
                bounds[0][axis][lane] = node.min[axis];
                bounds[1][axis][lane] = node.max[axis];
            }
            self.nodes[index].child[lane] = match node.kind {
                BuildKind::Leaf(first, count) => {
                    self.leaves += 1;
                    let start = self.packets.len() as u32;
                    for chunk in build.order[first..first + count].chunks(W) {
                        let mut packet = Tri4::default();
                        for (j, &i) in chunk.iter().enumerate() {
                            let t = &triangles[i as usize];
                            let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
                            for axis in 0..3 {
                                set_lane(&mut packet.v0[axis], j, t[0][axis]);
                                set_lane(&mut packet.e1[axis], j, e1[axis]);
                                set_lane(&mut packet.e2[axis], j, e2[axis]);
                            }
                        }
                        self.packets.push(packet);
                        self.order.extend(chunk);
                        self.order
                            .extend(std::iter::repeat_n(EMPTY, W - chunk.len()));
                    }
                    LEAF | (start << PACKET_BITS) | count.div_ceil(W) as u32
                }
                BuildKind::Inner(l, r) => {
                    let child = self.nodes.len();
                    self.nodes.push(Node::EMPTY);
                    self.fill(child, &[l, r], build, triangles);
                    child as u32
                }
            };
        }
    }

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

    /// The closest hit with `t` in `(t_min, t_max)`.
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
            return simd.vectorize(|| self.traverse(ray, t_min, t_max, accept, stack, simd));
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
                    let (mut mask, ts) = r.triangles(&self.packets[p], t_min, t_best);
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        let triangle = self.order[p * W + lane];
                        if ts[lane] < t_best && accept(triangle) {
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
                let (mut mask, entry) = boxes.enters(&r, node, t_min, t_best);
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
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
        // Skipping even triangles finds the first odd one; every layer is visited once.
        let hit = bvh.cast_filtered(&ray, 0.0, f32::MAX, |i| i % 2 == 1);
        assert_eq!(hit.map(|h| h.triangle), Some(1));
        let mut seen = Vec::new();
        assert!(!bvh.any_hit(&ray, 0.0, f32::MAX, |i, _| {
            seen.push(i);
            false
        }));
        seen.sort_unstable();
        assert_eq!(seen, (0..50).collect::<Vec<u32>>());
        assert!(bvh.any_hit(&ray, 0.0, f32::MAX, |i, _| i == 7));
    }

    /// Closest hits equal a brute-force scan over every triangle, for seeded random soups
    /// and rays (including axis-parallel ones).
    #[test]
    fn agrees_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let point = |rng: &mut ChaCha8Rng, s: f32| {
            Vec3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let tris: Vec<[Vec3; 3]> = (0..700)
            .map(|_| {
                let c = point(&mut rng, 1.0);
                [
                    c + point(&mut rng, 0.1),
                    c + point(&mut rng, 0.1),
                    c + point(&mut rng, 0.1),
                ]
            })
            .collect();
        let bvh = Bvh::build(&tris);
        // Scalar Möller–Trumbore over every triangle.
        let brute = |ray: &Ray| {
            let mut best: Option<(u32, f32)> = None;
            for (i, [a, b, c]) in tris.iter().enumerate() {
                let (e1, e2) = (*b - *a, *c - *a);
                let p = ray.direction.cross(e2);
                let det = e1.dot(p);
                if det.abs() < 1e-12 {
                    continue;
                }
                let s = ray.origin - *a;
                let u = s.dot(p) / det;
                let q = s.cross(e1);
                let v = ray.direction.dot(q) / det;
                let t = e2.dot(q) / det;
                let inside = u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0;
                if inside && t < best.map_or(f32::MAX, |b| b.1) {
                    best = Some((i as u32, t));
                }
            }
            best
        };
        let mut hits = 0;
        for k in 0..2000 {
            let origin = point(&mut rng, 2.0);
            let direction = if k % 10 == 0 {
                [Vec3::X, Vec3::NEG_Y, Vec3::Z][k % 3]
            } else {
                (point(&mut rng, 1.0) - origin * 0.5).normalize()
            };
            let ray = Ray { origin, direction };
            let got = bvh.cast(&ray, 0.0, f32::MAX).map(|h| (h.triangle, h.t));
            let want = brute(&ray);
            assert_eq!(got.map(|g| g.0), want.map(|w| w.0), "ray {k}");
            let (t_got, t_want) = (got.map_or(0.0, |g| g.1), want.map_or(0.0, |w| w.1));
            assert!(
                (t_got - t_want).abs() < 1e-5,
                "ray {k}: {t_got} vs {t_want}"
            );
            hits += usize::from(got.is_some());
        }
        assert!(hits > 300, "only {hits} of 2000 rays hit");
    }

    /// Both box tests, and the traversals built on them, give the same answers bit for bit:
    /// the masks and entry distances of random nodes equal a scalar slab test, and with AVX
    /// (where this machine has it) equal the two-halves test.
    #[test]
    fn box_tests_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut coordinate = |s: f32| rng.random_range(-s..s);
        let (mut entered, mut compared) = (0, 0);
        for k in 0..2000 {
            let mut node = Node::EMPTY;
            let filled = 1 + k % NODE_W;
            for lane in 0..filled {
                for axis in 0..3 {
                    let (a, b) = (coordinate(1.0), coordinate(1.0));
                    node.bounds[0][axis][lane] = a.min(b);
                    node.bounds[1][axis][lane] = a.max(b);
                }
            }
            let origin = Vec3::new(coordinate(2.0), coordinate(2.0), coordinate(2.0));
            // Towards a point among the boxes, or along an axis.
            let direction = if k % 7 == 0 {
                [Vec3::X, Vec3::NEG_Y, Vec3::Z][k % 3]
            } else {
                let target = Vec3::new(coordinate(0.5), coordinate(0.5), coordinate(0.5));
                (target - origin).normalize()
            };
            let r = RayLanes::new(&Ray { origin, direction });
            let (t_min, t_max) = (0.0, 5.0);
            let (mask, entry) = Halves.enters(&r, &node, t_min, t_max);
            assert_eq!(mask >> filled, 0, "an empty slot was entered");
            for (lane, &got) in entry.iter().enumerate().take(filled) {
                let (mut near, mut far) = (t_min, t_max);
                for axis in 0..3 {
                    let b = |bound: usize| node.bounds[bound][axis][lane];
                    near = near.max((b(r.near[axis]) - r.o[axis]) * r.inv[axis]);
                    far = far.min((b(1 - r.near[axis]) - r.o[axis]) * r.inv[axis]);
                }
                assert_eq!(mask >> lane & 1 == 1, near <= far, "node {k} lane {lane}");
                if near <= far {
                    assert_eq!(got.to_bits(), near.to_bits());
                    entered += 1;
                }
            }
            #[cfg(target_arch = "x86_64")]
            if let Some(simd) = V3::try_new() {
                let (avx_mask, avx_entry) = simd.vectorize(|| simd.enters(&r, &node, t_min, t_max));
                assert_eq!(avx_mask, mask, "node {k}");
                for lane in (0..NODE_W).filter(|l| mask >> l & 1 == 1) {
                    assert_eq!(avx_entry[lane].to_bits(), entry[lane].to_bits());
                }
                compared += 1;
            }
        }
        assert!(entered > 1000, "only {entered} boxes entered");
        if cfg!(target_arch = "x86_64") && compared == 0 {
            eprintln!("no AVX on this machine: only the two-halves test was checked");
        }
        // The traversals agree hit for hit on a soup.
        let tris: Vec<[Vec3; 3]> = (0..500)
            .map(|_| {
                let c = Vec3::new(coordinate(1.0), coordinate(1.0), coordinate(1.0));
                let mut corner =
                    || c + Vec3::new(coordinate(0.2), coordinate(0.2), coordinate(0.2));
                [corner(), corner(), corner()]
            })
            .collect();
        let bvh = Bvh::build(&tris);
        let mut stack = TraversalStack::default();
        for _ in 0..500 {
            let origin = Vec3::new(coordinate(2.0), coordinate(2.0), coordinate(2.0));
            let direction = (-origin + Vec3::splat(coordinate(0.5))).normalize();
            let ray = Ray { origin, direction };
            let plain = bvh.traverse(&ray, 0.0, f32::MAX, |_| true, &mut stack, Halves);
            let dispatched = bvh.cast(&ray, 0.0, f32::MAX);
            assert_eq!(
                plain.map(|h| (h.triangle, h.t.to_bits())),
                dispatched.map(|h| (h.triangle, h.t.to_bits()))
            );
        }
    }
}
