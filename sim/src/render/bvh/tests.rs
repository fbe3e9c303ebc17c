use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded point in the cube of half-side `s` about the origin.
fn point(rng: &mut ChaCha8Rng, s: f32) -> Vec3 {
    Vec3::new(
        rng.random_range(-s..s),
        rng.random_range(-s..s),
        rng.random_range(-s..s),
    )
}

/// A triangle whose vertices are each within `s` of `c` on every axis.
fn triangle_near(rng: &mut ChaCha8Rng, c: Vec3, s: f32) -> [Vec3; 3] {
    [c + point(rng, s), c + point(rng, s), c + point(rng, s)]
}

/// `n` triangles of spread `s`, each about its own point in the 2 m cube.
fn soup(rng: &mut ChaCha8Rng, n: usize, s: f32) -> Vec<[Vec3; 3]> {
    (0..n)
        .map(|_| {
            let c = point(rng, 1.0);
            triangle_near(rng, c, s)
        })
        .collect()
}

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
    let tris = soup(&mut rng, 700, 0.1);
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
            let mut corner = || c + Vec3::new(coordinate(0.2), coordinate(0.2), coordinate(0.2));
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

/// A tree built over one scene and refitted to the scene moved (groups of triangles moved as
/// rigid bodies, as links and objects are between two shots) finds the same hits, bit for
/// bit, as a tree built anew over the moved scene.
#[test]
fn a_refitted_tree_finds_what_a_new_one_finds() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    // 40 bodies of 25 triangles each.
    let bodies: Vec<Vec<[Vec3; 3]>> = (0..40)
        .map(|_| {
            let c = point(&mut rng, 1.0);
            (0..25).map(|_| triangle_near(&mut rng, c, 0.1)).collect()
        })
        .collect();
    let before: Vec<[Vec3; 3]> = bodies.iter().flatten().copied().collect();
    // Each body turned about its first vertex and moved by up to 40 cm.
    let after: Vec<[Vec3; 3]> = bodies
        .iter()
        .flat_map(|body| {
            let (axis, angle, shift) = (
                point(&mut rng, 1.0).normalize(),
                point(&mut rng, 1.0).x * 2.0,
                point(&mut rng, 0.4),
            );
            let rotation = rapier3d::math::Rotation::from_axis_angle(axis, angle);
            let pivot = body[0][0];
            body.iter()
                .map(|t| t.map(|p| pivot + rotation * (p - pivot) + shift))
                .collect::<Vec<_>>()
        })
        .collect();
    let mut refitted = Bvh::build(&before);
    assert!(refitted.refit(&after));
    let fresh = Bvh::build(&after);
    assert!(
        !refitted.refit(&after[1..]),
        "a different count must be refused"
    );
    let mut hits = 0;
    for k in 0..3000 {
        let origin = point(&mut rng, 2.0);
        // Every other ray aimed near a moved triangle.
        let aim = if k % 2 == 0 {
            let t = after[k % after.len()];
            (t[0] + t[1] + t[2]) / 3.0 + point(&mut rng, 0.02)
        } else {
            point(&mut rng, 1.0)
        };
        let ray = Ray {
            origin,
            direction: (aim - origin).normalize(),
        };
        let got = refitted
            .cast(&ray, 0.0, f32::MAX)
            .map(|h| (h.triangle, h.t.to_bits()));
        let want = fresh
            .cast(&ray, 0.0, f32::MAX)
            .map(|h| (h.triangle, h.t.to_bits()));
        assert_eq!(got, want, "ray {k}");
        hits += usize::from(got.is_some());
    }
    assert!(hits > 1200, "only {hits} of 3000 rays hit");
}

/// A tree large enough that its halves are built in parallel (`rayon::join`) is the same
/// tree, node for node and packet for packet, on one thread and on four.
#[test]
fn the_tree_does_not_depend_on_the_threads() -> Result<(), rayon::ThreadPoolBuildError> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let tris = soup(&mut rng, 6 * build::PARALLEL_MIN, 0.05);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map(|pool| pool.install(|| Bvh::build(&tris)))
    };
    let (serial, parallel) = (on(1)?, on(4)?);
    let bits = |b: &Bvh| {
        let nodes: Vec<(Vec<u32>, [u32; NODE_W])> = b
            .nodes
            .iter()
            .map(|n| {
                (
                    n.bounds
                        .iter()
                        .flatten()
                        .flatten()
                        .map(|x| x.to_bits())
                        .collect(),
                    n.child,
                )
            })
            .collect();
        let packets: Vec<u32> = b
            .packets
            .iter()
            .flat_map(|p| [p.v0, p.e1, p.e2])
            .flatten()
            .flat_map(|lanes| lanes.to_array())
            .map(f32::to_bits)
            .collect();
        (nodes, packets, b.order.clone(), b.leaves)
    };
    assert!(serial.nodes.len() > 100);
    assert!(bits(&serial) == bits(&parallel), "the trees differ");
    Ok(())
}
