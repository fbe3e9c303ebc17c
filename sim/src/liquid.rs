//! Water that rides along with its container while nothing moves it.
//!
//! A pour's water is tens of spheres, and every sphere in a cup or a bowl touches its
//! neighbours and the wall: their contacts were most of a pour's physics step, and for most
//! of an episode the water sits still, in the cup on the table, in the held cup between two
//! motions, in the bowl after the pour, where Rapier's spheres jitter too much ever to fall
//! asleep. So while a container is steady (not turning, and the effective gravity, gravity
//! less the container's acceleration, neither turning in it nor changing its strength) and
//! every sphere inside it has come to rest relative to it, those spheres are taken out of
//! the simulation and carried as balls of the container's own: the same radius, density and
//! friction at the same place, so the container weighs and balances as it did. As soon as
//! the effective gravity turns in the container by [`RELEASE_TURN_RAD`], changes by a fifth,
//! the container turns faster than 1 rad/s, or a free sphere comes within 2 mm of the water or
//! into the container, the spheres are handed back where they are, each moving with the
//! container at its point, and from there the water is simulated as before. Frozen balls
//! collide with nothing (what could touch them is inside the container); water that a free
//! sphere leans on does not freeze. A 3° turn moves a cup's free surface by under 2 mm at its
//! wall, less than half a sphere: it does not make the water flow. Spheres outside every
//! container's cavity (spilled, or in flight) are never frozen. Not covered: a finger or an
//! object reaching into a container passes through its frozen water until the container
//! moves (no task does that).

use std::collections::{BTreeMap, VecDeque};

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

use crate::TIMESTEP_SECS;
use crate::convert::{isometry_from_pose, pose_from_isometry, vector};
use crate::objects::ObjectModel;

/// Water's density, kg/m³.
const WATER_KG_M3: f64 = 1000.0;
/// Friction coefficient of a water sphere.
const WATER_FRICTION: f64 = 0.05;

/// How far the effective gravity may turn in the container's frame from where it pointed
/// when the water froze before the water is released, rad (3°).
pub(crate) const RELEASE_TURN_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;
/// How far it may turn while the water comes to rest for the water to freeze, rad (0.5°, so
/// 5°/s at most over [`CALM_STEPS`]).
const FREEZE_TURN_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// The effective gravity's magnitude, as a share of gravity's, outside which frozen water
/// is released (the container dropped, or jolted up).
const RELEASE_GRAVITY_SHARE: [f64; 2] = [0.8, 1.2];
/// Within which it may freeze.
const FREEZE_GRAVITY_SHARE: [f64; 2] = [0.95, 1.05];
/// The container's angular speed above which frozen water is released, rad/s.
const RELEASE_SPIN_RAD_S: f64 = 1.0;
/// Below which it may freeze, rad/s.
const FREEZE_SPIN_RAD_S: f64 = 0.5;
/// Steps the water must stay at rest, and the container steady, before it freezes (0.1 s).
const CALM_STEPS: u32 = 24;
/// How far a sphere's mean position in the container's frame over the second half of
/// [`CALM_STEPS`] may be from its mean over the first for the water to be at rest, m (a mean
/// 1 cm/s). Means, not velocities or single steps: a cup shivers in a grasp by about a
/// millimetre at the step rate (see [`ACCELERATION_WINDOW`]), and its water with it.
const CALM_DRIFT_M: f64 = 0.0005;
/// How far a sphere may be at any step of those from where it was at the first, m.
const CALM_SPREAD_M: f64 = 0.003;
/// How near a free sphere may come to water frozen in a container before that water goes
/// free, and how near one may be to water for that water to freeze, m (surface to surface):
/// frozen balls touch nothing, so free water must never reach them.
const CONTACT_GAP_M: f64 = 0.002;
/// Steps the container's velocity is averaged over to tell the acceleration the water feels
/// (50 ms): the mean of the last this many steps against the mean of the ones before. A
/// held cup's velocity alternates by tenths of a metre per second from step to step over a
/// few tenths of a millimetre; that is metres per second squared for a step, and moves no
/// water.
const ACCELERATION_WINDOW: usize = 12;

/// The collider of one water sphere, free or frozen.
pub(crate) fn water_ball(radius_m: f64) -> ColliderBuilder {
    ColliderBuilder::ball(radius_m as Real)
        .density(WATER_KG_M3 as Real)
        .friction(WATER_FRICTION as Real)
        .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
}

/// Gap, m, within which a water sphere's speculative contact is always kept.
const SPECULATIVE_KEEP_M: Real = 0.001;

/// The water's speculative contacts that can act within a step. Rapier keeps a solver contact
/// for every point pair within its prediction distance (5 mm), and a sphere beside a wall of
/// boxes has dozens of them (two thirds of a pour's water manifolds were 2 mm or more apart);
/// one that is further than 1 mm and does not close to 1 mm within the step at twice the
/// bodies' approach speed cannot push this step, so it is dropped before the solver sees it.
pub(crate) struct WaterContacts;

impl PhysicsHooks for WaterContacts {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let bodies = context.bodies;
        let [body1, body2] =
            [context.rigid_body1, context.rigid_body2].map(|b| b.and_then(|b| bodies.get(b)));
        let Some(manifold) = context.rigid_mut() else {
            return;
        };
        let normal = *manifold.normal;
        let velocity = |body: Option<&RigidBody>, point| {
            body.map_or(Vector::ZERO, |b| b.velocity_at_point(point))
        };
        let dt = TIMESTEP_SECS as Real;
        manifold.solver_contacts.retain(|contact| {
            contact.dist < SPECULATIVE_KEEP_M || {
                let approach = (velocity(body2, contact.anchor2)
                    - velocity(body1, contact.anchor1))
                .dot(normal)
                .min(0.0);
                contact.dist + 2.0 * approach * dt < SPECULATIVE_KEEP_M
            }
        });
    }
}

/// Every water sphere of a world, and every object that can hold them.
#[derive(Debug)]
pub(crate) struct Water {
    spheres: Vec<Sphere>,
    containers: Vec<Container>,
    /// Whether water at rest in a steady container freezes.
    enabled: bool,
}

#[derive(Debug)]
struct Sphere {
    body: RigidBodyHandle,
    radius_m: f64,
    frozen: Option<Frozen>,
}

/// A sphere carried by a container: which, the ball standing in for it, and its pose in the
/// container's frame.
#[derive(Clone, Copy, Debug)]
struct Frozen {
    container: usize,
    collider: ColliderHandle,
    local: Isometry3<f64>,
}

#[derive(Debug)]
struct Container {
    /// The object's name in the world.
    name: String,
    body: RigidBodyHandle,
    /// Its velocity over the last `2 ×` [`ACCELERATION_WINDOW`] steps, oldest first, m/s.
    velocities: VecDeque<Vector3<f64>>,
    /// The spell of calm under way, if any.
    calm: Option<Calm>,
    /// The effective gravity's direction in its frame when its water froze.
    frozen_down: Vector3<f64>,
}

/// Steps of water at rest in a steady container, counting towards its freezing.
#[derive(Debug)]
struct Calm {
    steps: u32,
    /// The effective gravity's direction in the container's frame when the spell began.
    down: Vector3<f64>,
    /// The spheres inside, where each was in the container's frame when the spell began,
    /// and the sums of where it has been over the spell's two halves.
    at: Vec<(usize, Vector3<f64>, [Vector3<f64>; 2])>,
}

/// What the water feels from its container this step.
struct Motion {
    /// The effective gravity's direction in the container's frame.
    down: Vector3<f64>,
    /// Its magnitude over gravity's.
    gravity_share: f64,
    /// The container's angular speed, rad/s.
    spin_rad_s: f64,
}

impl Motion {
    /// Whether water frozen with the effective gravity along `frozen_down` must go free.
    fn releases(&self, frozen_down: &Vector3<f64>) -> bool {
        self.down.angle(frozen_down) > RELEASE_TURN_RAD
            || !(RELEASE_GRAVITY_SHARE[0]..=RELEASE_GRAVITY_SHARE[1]).contains(&self.gravity_share)
            || self.spin_rad_s > RELEASE_SPIN_RAD_S
    }

    /// Whether the container is steady enough for water to freeze in it.
    fn steady(&self) -> bool {
        (FREEZE_GRAVITY_SHARE[0]..=FREEZE_GRAVITY_SHARE[1]).contains(&self.gravity_share)
            && self.spin_rad_s < FREEZE_SPIN_RAD_S
    }
}

impl Default for Water {
    fn default() -> Self {
        Self {
            spheres: Vec::new(),
            containers: Vec::new(),
            enabled: true,
        }
    }
}

impl Water {
    /// Adds spheres of `radius_m`, and makes every object of `objects` a container.
    pub(crate) fn add(
        &mut self,
        spheres: &[RigidBodyHandle],
        radius_m: f64,
        objects: impl IntoIterator<Item = (String, RigidBodyHandle)>,
    ) {
        self.spheres.extend(spheres.iter().map(|&body| Sphere {
            body,
            radius_m,
            frozen: None,
        }));
        for (name, body) in objects {
            if self.containers.iter().all(|c| c.body != body) {
                self.containers.push(Container {
                    name,
                    body,
                    velocities: VecDeque::with_capacity(2 * ACCELERATION_WINDOW + 1),
                    calm: None,
                    frozen_down: -Vector3::z(),
                });
            }
        }
    }

    /// Whether there is any water.
    pub(crate) fn is_empty(&self) -> bool {
        self.spheres.is_empty()
    }

    /// Whether some water is frozen in `container` (any container when `None`).
    pub(crate) fn is_frozen(&self, container: Option<RigidBodyHandle>) -> bool {
        self.spheres.iter().any(|s| {
            s.frozen
                .is_some_and(|f| container.is_none_or(|c| self.containers[f.container].body == c))
        })
    }

    /// Where a frozen sphere is, or `None` when `body` is not one.
    pub(crate) fn frozen_pose(
        &self,
        body: RigidBodyHandle,
        physics: &PhysicsWorld,
    ) -> Option<Isometry3<f64>> {
        let frozen = self.spheres.iter().find(|s| s.body == body)?.frozen?;
        let container = physics.bodies.get(self.containers[frozen.container].body)?;
        Some(isometry_from_pose(container.position()) * frozen.local)
    }

    /// Releases the water frozen in `body`, or in the container `body` is frozen in: before
    /// a teleport, which would otherwise carry frozen water along or be undone.
    pub(crate) fn release_around(&mut self, body: RigidBodyHandle, physics: &mut PhysicsWorld) {
        let frozen_in = self
            .spheres
            .iter()
            .find(|s| s.body == body)
            .and_then(|s| s.frozen)
            .map(|f| f.container);
        let container = self.containers.iter().position(|c| c.body == body);
        for c in frozen_in.into_iter().chain(container) {
            self.release(c, physics);
            self.containers[c].calm = None;
        }
    }

    /// Turns freezing on or off; off releases the water frozen now.
    pub(crate) fn set_enabled(&mut self, on: bool, physics: &mut PhysicsWorld) {
        self.enabled = on;
        if !on {
            for c in 0..self.containers.len() {
                self.release(c, physics);
                self.containers[c].calm = None;
            }
        }
    }

    /// After a physics step: in each container, releases the frozen water if the container
    /// has started to move it, or freezes the water inside once it has been at rest in a
    /// steady container for [`CALM_STEPS`].
    pub(crate) fn update(
        &mut self,
        physics: &mut PhysicsWorld,
        objects: &BTreeMap<String, ObjectModel>,
        gravity: &Vector3<f64>,
    ) {
        if self.spheres.is_empty() {
            return;
        }
        for c in 0..self.containers.len() {
            let Some(motion) = self.containers[c].motion(physics, gravity) else {
                continue;
            };
            let holds_frozen = self
                .spheres
                .iter()
                .any(|s| s.frozen.is_some_and(|f| f.container == c));
            if holds_frozen {
                if motion.releases(&self.containers[c].frozen_down)
                    || self.free_water_reaches(c, objects.get(&self.containers[c].name), physics)
                {
                    self.release(c, physics);
                }
                continue;
            }
            let container = &mut self.containers[c];
            // A spell of calm ends when the container stops being steady or the effective
            // gravity turns in it.
            let turned = container
                .calm
                .as_ref()
                .is_some_and(|calm| motion.down.angle(&calm.down) > FREEZE_TURN_RAD);
            if !self.enabled || !motion.steady() || turned {
                container.calm = None;
                continue;
            }
            let Some(model) = objects.get(&container.name) else {
                continue;
            };
            let Some(inside) = self.free_inside(c, model, physics) else {
                continue;
            };
            if let Some(inside) = self.containers[c].calm_step(motion.down, inside) {
                // Water that another free sphere leans on stays free with it.
                let balls: Vec<_> = inside
                    .iter()
                    .filter_map(|&k| self.free_ball(k, physics))
                    .collect();
                if !self.free_sphere_near(&balls, |k| inside.contains(&k), physics) {
                    self.freeze(c, &inside, physics);
                }
            }
        }
    }

    /// Centre and radius of sphere `k` while it is free.
    fn free_ball(&self, k: usize, physics: &PhysicsWorld) -> Option<(Vector3<f64>, f64)> {
        let sphere = &self.spheres[k];
        if sphere.frozen.is_some() {
            return None;
        }
        let t = physics.bodies.get(sphere.body)?.translation();
        Some((
            Vector3::new(t.x as f64, t.y as f64, t.z as f64),
            sphere.radius_m,
        ))
    }

    /// Whether a free sphere not `skipped` is within [`CONTACT_GAP_M`] of one of `balls`
    /// (centres and radii).
    fn free_sphere_near(
        &self,
        balls: &[(Vector3<f64>, f64)],
        skipped: impl Fn(usize) -> bool,
        physics: &PhysicsWorld,
    ) -> bool {
        (0..self.spheres.len()).any(|k| {
            let Some((p, r)) = self.free_ball(k, physics).filter(|_| !skipped(k)) else {
                return false;
            };
            balls
                .iter()
                .any(|(q, rq)| (p - q).norm() < r + rq + CONTACT_GAP_M)
        })
    }

    /// Whether free water has reached the water frozen in container `c`: a free sphere in its
    /// cavity (`model`'s) or within [`CONTACT_GAP_M`] of a frozen ball. Frozen balls touch
    /// nothing (see [`Water::freeze`]), so such water must meet water again.
    fn free_water_reaches(
        &self,
        c: usize,
        model: Option<&ObjectModel>,
        physics: &PhysicsWorld,
    ) -> bool {
        let Some(container) = physics.bodies.get(self.containers[c].body) else {
            return false;
        };
        let world_from_container = isometry_from_pose(container.position());
        let frozen: Vec<_> = self
            .spheres
            .iter()
            .filter_map(|s| {
                let f = s.frozen.filter(|f| f.container == c)?;
                let centre = world_from_container * Point3::from(f.local.translation.vector);
                Some((centre.coords, s.radius_m))
            })
            .collect();
        let container_from_world = world_from_container.inverse();
        let in_cavity = |k: usize| {
            self.free_ball(k, physics).is_some_and(|(p, _)| {
                model.is_some_and(|m| {
                    m.cavity_contains(&(container_from_world * Point3::from(p)), 0.0)
                })
            })
        };
        (0..self.spheres.len()).any(in_cavity) || self.free_sphere_near(&frozen, |_| false, physics)
    }

    /// The free spheres inside container `c`'s cavity, with where they are in its frame.
    fn free_inside(
        &self,
        c: usize,
        model: &ObjectModel,
        physics: &PhysicsWorld,
    ) -> Option<Vec<(usize, Vector3<f64>)>> {
        let container = physics.bodies.get(self.containers[c].body)?;
        let container_from_world = isometry_from_pose(container.position()).inverse();
        let mut inside = Vec::new();
        for (k, sphere) in self.spheres.iter().enumerate() {
            if sphere.frozen.is_some() {
                continue;
            }
            let Some(body) = physics.bodies.get(sphere.body) else {
                continue;
            };
            let t = body.translation();
            let local = container_from_world * Point3::new(t.x as f64, t.y as f64, t.z as f64);
            if model.cavity_contains(&local, 0.0) {
                inside.push((k, local.coords));
            }
        }
        Some(inside)
    }

    /// Takes the spheres `inside` out of the simulation and gives container `c` a ball for
    /// each, where the sphere is now. The balls carry mass and nothing else: they collide
    /// with nothing, for all that could touch them is inside the container, the water that
    /// is frozen with them or free water that arrives, which releases them.
    fn freeze(&mut self, c: usize, inside: &[usize], physics: &mut PhysicsWorld) {
        let container_body = self.containers[c].body;
        let Some(container) = physics.bodies.get(container_body) else {
            return;
        };
        let container_from_world = isometry_from_pose(container.position()).inverse();
        for &k in inside {
            let sphere = &mut self.spheres[k];
            let Some(body) = physics.bodies.get_mut(sphere.body) else {
                continue;
            };
            let local = container_from_world * isometry_from_pose(body.position());
            body.set_enabled(false);
            let collider = physics.colliders.insert_with_parent(
                water_ball(sphere.radius_m)
                    .translation(vector(&local.translation.vector))
                    .collision_groups(InteractionGroups::none()),
                container_body,
                &mut physics.bodies,
            );
            sphere.frozen = Some(Frozen {
                container: c,
                collider,
                local,
            });
        }
        refresh_mass(container_body, physics);
    }

    /// Hands every sphere frozen in container `c` back to the simulation where it is,
    /// moving with the container at its point.
    fn release(&mut self, c: usize, physics: &mut PhysicsWorld) {
        let container_body = self.containers[c].body;
        let mut released = false;
        for sphere in &mut self.spheres {
            let Some(Frozen {
                container, local, ..
            }) = sphere.frozen
            else {
                continue;
            };
            if container != c {
                continue;
            }
            if let Some(Frozen { collider, .. }) = sphere.frozen.take() {
                physics.colliders.remove(
                    collider,
                    &mut physics.islands,
                    &mut physics.bodies,
                    &mut physics.soft_bodies,
                    true,
                );
                released = true;
            }
            let Some(container) = physics.bodies.get(container_body) else {
                continue;
            };
            // The container's velocity field as it was with the water aboard.
            let pose = isometry_from_pose(container.position()) * local;
            let velocity = container.velocity_at_point(vector(&pose.translation.vector));
            if let Some(body) = physics.bodies.get_mut(sphere.body) {
                body.set_position(pose_from_isometry(&pose), true);
                body.set_linvel(velocity, true);
                body.set_angvel(Vector::ZERO, true);
                body.set_enabled(true);
            }
        }
        if released {
            refresh_mass(container_body, physics);
        }
    }
}

/// Recomputes `body`'s mass from its colliders now (Rapier would at the next step) and keeps
/// the velocity of every point of it: the centre of mass moved, and Rapier's linear velocity
/// is the centre of mass's.
fn refresh_mass(body: RigidBodyHandle, physics: &mut PhysicsWorld) {
    let PhysicsWorld {
        bodies, colliders, ..
    } = physics;
    let Some(body) = bodies.get_mut(body) else {
        return;
    };
    let before = body.center_of_mass();
    body.recompute_mass_properties_from_colliders(colliders);
    let moved = body.center_of_mass() - before;
    let linvel = body.linvel() + body.angvel().cross(moved);
    body.set_linvel(linvel, false);
}

impl Container {
    /// What its water feels this step; `None` when its body is gone.
    fn motion(&mut self, physics: &PhysicsWorld, gravity: &Vector3<f64>) -> Option<Motion> {
        let body = physics.bodies.get(self.body)?;
        let world_from_container = isometry_from_pose(body.position());
        let (v, w) = (body.linvel(), body.angvel());
        let velocity = Vector3::new(v.x as f64, v.y as f64, v.z as f64);
        let effective = gravity - self.acceleration(velocity);
        Some(Motion {
            down: world_from_container.rotation.inverse() * effective.normalize(),
            gravity_share: effective.norm() / gravity.norm(),
            spin_rad_s: Vector3::new(w.x as f64, w.y as f64, w.z as f64).norm(),
        })
    }

    /// The change between the mean velocities of the last two [`ACCELERATION_WINDOW`]s after
    /// adding `velocity`, 0 until there are both, m/s².
    fn acceleration(&mut self, velocity: Vector3<f64>) -> Vector3<f64> {
        self.velocities.push_back(velocity);
        if self.velocities.len() > 2 * ACCELERATION_WINDOW {
            self.velocities.pop_front();
        }
        if self.velocities.len() < 2 * ACCELERATION_WINDOW {
            return Vector3::zeros();
        }
        let before: Vector3<f64> = self.velocities.iter().take(ACCELERATION_WINDOW).sum();
        let last: Vector3<f64> = self.velocities.iter().skip(ACCELERATION_WINDOW).sum();
        let n = ACCELERATION_WINDOW as f64;
        (last - before) / (n * n * TIMESTEP_SECS)
    }

    /// One steady step with the free spheres `inside` where they are: returns them when the
    /// spell of calm is complete and they have stayed at rest, so that they freeze.
    fn calm_step(
        &mut self,
        down: Vector3<f64>,
        inside: Vec<(usize, Vector3<f64>)>,
    ) -> Option<Vec<usize>> {
        // At rest: the same spheres inside as when the spell began, none far from where it
        // was then.
        let still = self.calm.as_ref().is_none_or(|calm| {
            inside.len() == calm.at.len()
                && inside
                    .iter()
                    .zip(&calm.at)
                    .all(|((k, p), (k0, p0, _))| k == k0 && (p - p0).norm() < CALM_SPREAD_M)
        });
        if !still || inside.is_empty() {
            self.calm = None;
            return None;
        }
        let calm = self.calm.get_or_insert_with(|| Calm {
            steps: 0,
            down,
            at: inside
                .iter()
                .map(|&(k, p)| (k, p, [Vector3::zeros(); 2]))
                .collect(),
        });
        let half = usize::from(calm.steps >= CALM_STEPS / 2);
        for ((_, p), (_, _, sums)) in inside.iter().zip(&mut calm.at) {
            sums[half] += p;
        }
        calm.steps += 1;
        if calm.steps < CALM_STEPS {
            return None;
        }
        let n = f64::from(CALM_STEPS / 2);
        let at_rest = calm
            .at
            .iter()
            .all(|(_, _, [a, b])| ((b - a) / n).norm() < CALM_DRIFT_M);
        self.calm = None;
        if !at_rest {
            return None;
        }
        self.frozen_down = down;
        Some(inside.into_iter().map(|(k, _)| k).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Solver contacts between a water sphere `gap_m` above a fixed box, falling at `speed`
    /// m/s, in a step with `hooks`.
    fn solver_contacts(gap_m: Real, speed: Real, hooks: &dyn PhysicsHooks) -> usize {
        let mut physics = PhysicsWorld::new();
        physics.integration_parameters.dt = TIMESTEP_SECS as Real;
        physics
            .integration_parameters
            .normalized_prediction_distance = 0.005;
        let ground = physics.bodies.insert(RigidBodyBuilder::fixed());
        physics.colliders.insert_with_parent(
            ColliderBuilder::cuboid(0.05, 0.05, 0.01),
            ground,
            &mut physics.bodies,
        );
        let radius = 0.0045;
        let ball = physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, 0.01 + radius + gap_m))
                .linvel(Vector::new(0.0, 0.0, -speed)),
        );
        physics
            .colliders
            .insert_with_parent(water_ball(radius as f64), ball, &mut physics.bodies);
        physics.step_with_events(hooks, &());
        physics
            .narrow_phase
            .contact_pairs()
            .filter_map(|pair| match &pair.contacts {
                PairContacts::Rigid(rigid) => Some(rigid),
                PairContacts::Soft { .. } => None,
            })
            .flat_map(|rigid| &rigid.manifolds)
            .map(|manifold| manifold.data.solver_contacts.len())
            .sum()
    }

    /// A sphere at rest 3 mm from a wall hands the solver nothing; within 1 mm, or closing the
    /// gap within the step, it keeps its contact.
    #[test]
    fn only_speculative_contacts_that_can_close_reach_the_solver() {
        let hooks = WaterContacts;
        // Rapier alone keeps the far one too: the hook is what drops it.
        assert_eq!(solver_contacts(0.003, 0.0, &()), 1);
        assert_eq!(solver_contacts(0.003, 0.0, &hooks), 0);
        assert_eq!(solver_contacts(0.0005, 0.0, &hooks), 1);
        assert_eq!(solver_contacts(0.003, 0.5, &hooks), 1);
    }
}
