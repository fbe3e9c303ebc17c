//! Where the physics steps spend their time: Rapier's per-stage counters summed over steps.

use rapier3d::counters::Counters;

/// Rapier's counters of every step since profiling began, summed.
///
/// Times are wall-clock milliseconds of this process, so they are only comparable between
/// runs on the same quiet machine; the counts are deterministic.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhysicsProfile {
    /// Physics steps summed.
    pub steps: u64,
    /// The joint motors' update before each step (gravity compensation), ms.
    pub motors_ms: f64,
    /// The whole of Rapier's step, ms.
    pub step_ms: f64,
    /// Propagating changes made between steps (poses set, bodies woken), ms.
    pub user_changes_ms: f64,
    /// The broad phase: which colliders' bounding boxes overlap, ms.
    pub broad_phase_ms: f64,
    /// The narrow phase: the contacts of every overlapping pair, ms.
    pub narrow_phase_ms: f64,
    /// Islands and sleeping, and the solver's contact graph, ms.
    pub islands_ms: f64,
    /// The constraint solver and the position update, ms.
    pub solver_ms: f64,
    /// Continuous collision detection, ms.
    pub ccd_ms: f64,
    /// Kinematics and mass properties of the bodies after the solve, ms.
    pub update_ms: f64,
    /// Collider pairs the narrow phase tracked, summed over steps.
    pub contact_pairs: u64,
    /// Contact points handed to the solver, summed over steps.
    pub contact_points: u64,
    /// Contact manifolds and joints handed to the solver, summed over steps.
    pub constraints: u64,
    /// Steps taken with water in the world.
    #[serde(default)]
    pub water_steps: u64,
    /// Of those, the steps with water riding along frozen (see [`SimWorld::add_liquid`]).
    ///
    /// [`SimWorld::add_liquid`]: crate::SimWorld::add_liquid
    #[serde(default)]
    pub water_frozen_steps: u64,
}

impl PhysicsProfile {
    /// Adds one step's counters (Rapier resets them at every step) and the motors' time.
    pub(crate) fn add_step(&mut self, counters: &Counters, motors_ms: f64) {
        let stages = &counters.stages;
        self.steps += 1;
        self.motors_ms += motors_ms;
        self.step_ms += counters.step_time_ms();
        self.user_changes_ms += stages.user_changes.time_ms();
        self.broad_phase_ms +=
            counters.cd.broad_phase_time.time_ms() + counters.cd.final_broad_phase_time.time_ms();
        self.narrow_phase_ms += counters.cd.narrow_phase_time.time_ms();
        self.islands_ms += stages.island_construction_time.time_ms()
            + stages.island_constraints_collection_time.time_ms();
        self.solver_ms += stages.solver_time.time_ms();
        self.ccd_ms += stages.ccd_time.time_ms();
        self.update_ms += stages.update_time.time_ms();
        self.contact_pairs += counters.cd.ncontact_pairs as u64;
        self.contact_points += counters.solver.ncontacts as u64;
        self.constraints += counters.solver.nconstraints as u64;
    }

    /// Counts one step's water: whether there is any, and whether some of it is frozen.
    pub(crate) fn add_water(&mut self, any: bool, frozen: bool) {
        self.water_steps += u64::from(any);
        self.water_frozen_steps += u64::from(frozen);
    }

    /// The named stages with their summed times, ms, in the order of a step; the step's
    /// remainder (what no stage timer covers) last.
    pub fn stages(&self) -> Vec<(&'static str, f64)> {
        let named = [
            ("motors", self.motors_ms),
            ("user changes", self.user_changes_ms),
            ("broad phase", self.broad_phase_ms),
            ("narrow phase", self.narrow_phase_ms),
            ("islands", self.islands_ms),
            ("solver", self.solver_ms),
            ("ccd", self.ccd_ms),
            ("body update", self.update_ms),
        ];
        let covered: f64 = named[1..].iter().map(|(_, ms)| ms).sum();
        let mut stages = named.to_vec();
        stages.push(("other", (self.step_ms - covered).max(0.0)));
        stages
    }

    /// The profile as a table: each stage's total and per-step time and its share of the
    /// physics time, then the mean contact counts per step.
    pub fn table(&self) -> String {
        let total = self.motors_ms + self.step_ms;
        let steps = self.steps.max(1) as f64;
        let mut out = format!(
            "{} physics steps, {:.0} ms ({:.1} µs a step)\n\
             | stage | total, ms | per step, µs | share |\n| --- | --- | --- | --- |\n",
            self.steps,
            total,
            1e3 * total / steps
        );
        for (name, ms) in self.stages() {
            let share = if total > 0.0 { 100.0 * ms / total } else { 0.0 };
            out += &format!(
                "| {name} | {ms:.0} | {:.1} | {share:.1} % |\n",
                1e3 * ms / steps
            );
        }
        out += &format!(
            "per step: {:.1} collider pairs, {:.1} contact points, {:.1} constraints\n",
            self.contact_pairs as f64 / steps,
            self.contact_points as f64 / steps,
            self.constraints as f64 / steps
        );
        if self.water_steps > 0 {
            out += &format!(
                "water frozen in its container for {} of {} steps ({:.1} %)\n",
                self.water_frozen_steps,
                self.water_steps,
                100.0 * self.water_frozen_steps as f64 / self.water_steps as f64
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use crate::{ObjectPlacement, SimWorld, WorldSpec};

    #[test]
    fn a_profile_counts_every_step_and_a_landing_cups_contacts() -> Result<(), crate::SimError> {
        let spec = WorldSpec {
            objects: vec![ObjectPlacement {
                instance: "water_cup_09".into(),
                world_from_object: None,
            }],
            ..Default::default()
        };
        let mut world = SimWorld::new(spec, 3)?;
        for _ in 0..10 {
            world.step();
        }
        assert!(world.profile().is_none(), "profiling is off until started");
        world.start_profiling();
        for _ in 0..48 {
            world.step();
        }
        let Some(profile) = world.profile() else {
            panic!("profiling was started");
        };
        assert_eq!(profile.steps, 48);
        // The cup stands on the table: its base touches it at three points or more.
        assert!(
            profile.contact_points >= 3 * 48,
            "{} contact points",
            profile.contact_points
        );
        assert!(
            profile.step_ms > 0.0 && profile.narrow_phase_ms > 0.0,
            "{profile:?}"
        );
        let stages: f64 = profile.stages()[1..].iter().map(|(_, ms)| ms).sum();
        assert!(
            stages >= profile.step_ms - 1e-9,
            "{stages} < {}",
            profile.step_ms
        );
        assert!(profile.table().starts_with("48 physics steps"));
        Ok(())
    }
}
