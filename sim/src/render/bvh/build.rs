//! The binned SAH build of the binary tree, its collapse into the 8-wide tree, and the refit
//! of a built tree to moved triangles.

#[cfg(target_arch = "x86_64")]
use pulp::x86::V3;
use rapier3d::math::Vector as Vec3;

use super::{
    BOX_PAD_M, Bvh, EMPTY, LEAF, NODE_W, Node, PACKET_BITS, Tri4, W, leaf_range, set_lane,
};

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

/// The binary build tree: the triangles' build order, which leaves index, and the nodes.
struct BuildTree {
    order: Vec<u32>,
    nodes: Vec<BuildNode>,
}

/// Triangles a subtree needs before its two halves are built in parallel.
pub(super) const PARALLEL_MIN: usize = 2048;

/// Binary SAH builder state: the triangles' boxes and centroids, by input index.
struct Builder<'a> {
    bounds: &'a [(Vec3, Vec3)],
    centroids: &'a [Vec3],
}

impl Builder<'_> {
    /// Builds the subtree over `order`, the triangles at positions `first..` of the build
    /// order (which it partitions in place), appending its nodes to `nodes`; returns the
    /// subtree root's index there. Large subtrees build their halves in parallel, each into
    /// nodes of its own appended afterwards: the tree is the same whatever the threads.
    fn build(
        &self,
        order: &mut [u32],
        first: usize,
        depth: usize,
        nodes: &mut Vec<BuildNode>,
    ) -> usize {
        let count = order.len();
        let (mut min, mut max) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        let (mut cmin, mut cmax) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for &i in order.iter() {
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
            return leaf(nodes);
        }
        let left = match self.sah_split(order, min, max, cmin, cmax, depth) {
            Some(left) => left,
            None if count <= MAX_LEAF => return leaf(nodes),
            // Coincident centroids or a deep tree: halve.
            None => {
                let axis = (cmax - cmin).max_position();
                let centroids = self.centroids;
                order.select_nth_unstable_by(count / 2, |&a, &b| {
                    centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
                });
                count / 2
            }
        };
        let (lo, hi) = order.split_at_mut(left);
        let (l, r) = if count >= PARALLEL_MIN {
            let ((l, left_nodes), (r, right_nodes)) = rayon::join(
                || {
                    let mut own = Vec::new();
                    (self.build(lo, first, depth + 1, &mut own), own)
                },
                || {
                    let mut own = Vec::new();
                    (self.build(hi, first + left, depth + 1, &mut own), own)
                },
            );
            (
                append(nodes, left_nodes) + l,
                append(nodes, right_nodes) + r,
            )
        } else {
            let l = self.build(lo, first, depth + 1, nodes);
            (l, self.build(hi, first + left, depth + 1, nodes))
        };
        nodes.push(BuildNode {
            min,
            max,
            kind: BuildKind::Inner(l, r),
        });
        nodes.len() - 1
    }

    /// Partitions `order` by the cheapest binned SAH split over the three axes and returns
    /// the left count, or `None` when a leaf is cheaper (and allowed) or nothing separates.
    fn sah_split(
        &self,
        order: &mut [u32],
        min: Vec3,
        max: Vec3,
        cmin: Vec3,
        cmax: Vec3,
        depth: usize,
    ) -> Option<usize> {
        if depth >= SAH_DEPTH {
            return None;
        }
        let count = order.len();
        let extent = cmax - cmin;
        let mut best = (f32::MAX, 0usize, 0usize);
        for axis in 0..3 {
            if extent[axis] <= 1e-9 {
                continue;
            }
            let scale = BINS as f32 / extent[axis];
            let mut bin_count = [0usize; BINS];
            let mut bin_bounds = [(Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)); BINS];
            for &i in order.iter() {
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
        let mut left = 0;
        for k in 0..order.len() {
            let c = self.centroids[order[k] as usize][axis];
            if ((((c - cmin[axis]) * scale) as usize).min(BINS - 1)) < split {
                order.swap(k, left);
                left += 1;
            }
        }
        Some(left)
    }
}

/// Appends the nodes of a subtree built on its own to `nodes`, its child indices moved with
/// them; returns the offset they moved by.
fn append(nodes: &mut Vec<BuildNode>, subtree: Vec<BuildNode>) -> usize {
    let base = nodes.len();
    nodes.extend(subtree.into_iter().map(|mut node| {
        if let BuildKind::Inner(l, r) = node.kind {
            node.kind = BuildKind::Inner(l + base, r + base);
        }
        node
    }));
    base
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
        let builder = Builder {
            bounds: &bounds,
            centroids: &centroids,
        };
        let mut build = BuildTree {
            order: (0..triangles.len() as u32).collect(),
            nodes: Vec::new(),
        };
        let root = builder.build(&mut build.order, 0, 0, &mut build.nodes);
        bvh.nodes.push(Node::EMPTY);
        bvh.fill(0, &[root], &build, triangles);
        bvh
    }

    /// Fills node `index` with `children` of the build tree, opening the largest inner
    /// children until all eight slots are used.
    fn fill(
        &mut self,
        index: usize,
        children: &[usize],
        build: &BuildTree,
        triangles: &[[Vec3; 3]],
    ) {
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
            self.nodes[index].set_box(lane, node.min, node.max);
            self.nodes[index].child[lane] = match node.kind {
                BuildKind::Leaf(first, count) => {
                    self.leaves += 1;
                    let start = self.packets.len() as u32;
                    for chunk in build.order[first..first + count].chunks(W) {
                        let mut packet = Tri4::default();
                        for (j, &i) in chunk.iter().enumerate() {
                            packet.set(j, &triangles[i as usize]);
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
}

impl Node {
    /// Sets child `lane`'s box to bound `min`–`max`, padded by [`BOX_PAD_M`].
    fn set_box(&mut self, lane: usize, min: Vec3, max: Vec3) {
        for axis in 0..3 {
            self.bounds[0][axis][lane] = min[axis] - BOX_PAD_M;
            self.bounds[1][axis][lane] = max[axis] + BOX_PAD_M;
        }
    }
}

impl Tri4 {
    /// Puts triangle `t` into lane `lane`, prepared for Möller–Trumbore.
    fn set(&mut self, lane: usize, t: &[Vec3; 3]) {
        let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
        for axis in 0..3 {
            set_lane(&mut self.v0[axis], lane, t[0][axis]);
            set_lane(&mut self.e1[axis], lane, e1[axis]);
            set_lane(&mut self.e2[axis], lane, e2[axis]);
        }
    }
}

impl Bvh {
    /// Moves the triangles to `triangles` (the same ones, in the same order, moved) and refits
    /// every box to them, keeping the tree. A cast then finds the same closest hits as in a
    /// hierarchy built anew over `triangles`; only its speed depends on how far the triangles
    /// moved from where the tree was built. False, and nothing changed, where the count
    /// differs.
    pub fn refit(&mut self, triangles: &[[Vec3; 3]]) -> bool {
        if triangles.len() != self.triangles {
            return false;
        }
        if self.nodes.is_empty() {
            return true;
        }
        for (p, packet) in self.packets.iter_mut().enumerate() {
            for j in 0..W {
                let i = self.order[p * W + j];
                if i == EMPTY {
                    continue;
                }
                packet.set(j, &triangles[i as usize]);
            }
        }
        self.refit_node(0, triangles);
        true
    }

    /// Refits node `index`'s child boxes, children first; returns the node's whole box.
    fn refit_node(&mut self, index: usize, triangles: &[[Vec3; 3]]) -> (Vec3, Vec3) {
        let mut whole = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for lane in 0..NODE_W {
            let child = self.nodes[index].child[lane];
            if child == EMPTY {
                continue;
            }
            let (min, max) = if child & LEAF != 0 {
                let (start, n) = leaf_range(child);
                self.order[start * W..(start + n) * W]
                    .iter()
                    .filter(|&&i| i != EMPTY)
                    .map(|&i| &triangles[i as usize])
                    .fold(
                        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
                        |(min, max), t| {
                            (
                                min.min(t[0]).min(t[1]).min(t[2]),
                                max.max(t[0]).max(t[1]).max(t[2]),
                            )
                        },
                    )
            } else {
                self.refit_node(child as usize, triangles)
            };
            self.nodes[index].set_box(lane, min, max);
            whole = (whole.0.min(min), whole.1.max(max));
        }
        whole
    }
}
