//! The validation layer: [`Scenario::validate`], one step per section of the scenario; the
//! constructors that validate what they read ([`Scenario::load`], [`Scenario::from_json`]);
//! and [`ValidScenario`], a scenario that passed, with the support cells its check built.
//!
//! The last check builds the support cells, so this layer sits above
//! [`crate::physics::support`] (which reads the configuration in [`crate::scenario`]); the
//! configuration and the outline geometry do not depend on the physics. The simulation and the
//! task take a [`ValidScenario`], so a scenario is checked and its cells are built once,
//! however many trials and copies it serves.

use crate::error::{PmetError, Result};
use crate::physics::support::SupportCells;
use crate::scenario::{MuField, RegionShape, Scenario, SupportRegion, SHIPPED};
use std::f64::consts::PI;
use std::sync::Arc;

/// A scenario that passed [`Scenario::validate`], with its support cells as the check built
/// them, before a table's seeded imperfection (which [`crate::physics::World::new`] applies).
/// Shared: a clone is a reference count, so every trial, copy and snapshot of a table shares
/// one. The only way to get one is [`ValidScenario::new`], which validates.
#[derive(Debug, Clone)]
pub struct ValidScenario {
    inner: Arc<(Scenario, SupportCells)>,
}

impl ValidScenario {
    /// Validate `scenario` ([`Scenario::validate`]), keeping the support cells it builds.
    pub fn new(scenario: Scenario) -> Result<ValidScenario> {
        let cells = scenario.check()?;
        Ok(ValidScenario {
            inner: Arc::new((scenario, cells)),
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.inner.0
    }

    /// The support cells before the imperfection (grid, loads, region coefficients).
    pub fn cells(&self) -> &SupportCells {
        &self.inner.1
    }

    /// Whether `self` and `other` are one validation (clones of one [`ValidScenario::new`]).
    pub fn shares(&self, other: &ValidScenario) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner)
    }
}

/// Equal when the scenarios are (the cells are a function of the scenario).
impl PartialEq for ValidScenario {
    fn eq(&self, other: &ValidScenario) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner) || self.scenario() == other.scenario()
    }
}

impl std::ops::Deref for ValidScenario {
    type Target = Scenario;
    fn deref(&self) -> &Scenario {
        &self.inner.0
    }
}

impl ValidScenario {
    /// A shipped scenario by name, or a JSON file by path, validated. (A suite table's name is
    /// [`crate::suite::TableSource::load`]'s: the one loader of every name.)
    pub fn load(name_or_path: &str) -> Result<ValidScenario> {
        if let Some((_, text)) = SHIPPED.iter().find(|(n, _)| *n == name_or_path) {
            return ValidScenario::from_json(text, name_or_path);
        }
        match std::fs::read_to_string(name_or_path) {
            Ok(text) => ValidScenario::from_json(&text, name_or_path),
            Err(e) => Err(PmetError::UnknownScenario {
                name: name_or_path.to_string(),
                known: Scenario::shipped_names().join(", "),
                reason: e.to_string(),
            }),
        }
    }

    /// Parse and validate JSON text; `origin` names the source in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<ValidScenario> {
        ValidScenario::new(Scenario::parse(
            &mut serde_json::Deserializer::from_str(text),
            origin,
        )?)
    }
}

impl serde::Serialize for ValidScenario {
    /// As its scenario.
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.scenario().serialize(s)
    }
}

impl Scenario {
    /// A shipped scenario by name, or a JSON file by path, validated
    /// ([`ValidScenario::load`], without its cells).
    pub fn load(name_or_path: &str) -> Result<Scenario> {
        ValidScenario::load(name_or_path).map(|v| v.scenario().clone())
    }

    /// Parse and validate JSON text; `origin` names the source in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Scenario> {
        ValidScenario::from_json(text, origin).map(|v| v.scenario().clone())
    }

    /// Check every value against its range, and the outline and support geometry. The sections
    /// are checked in the order of the scenario file, and the first bad value is the error.
    /// ([`ValidScenario::new`] checks and keeps the result.)
    pub fn validate(&self) -> Result<()> {
        self.check().map(drop)
    }

    /// [`Scenario::validate`], returning the support cells the last check builds.
    fn check(&self) -> Result<SupportCells> {
        self.validate_object()?;
        self.validate_support()?;
        self.validate_finger()?;
        self.validate_push()?;
        self.validate_sensors()?;
        self.validate_perception()?;
        self.validate_physics()?;
        self.validate_table()?;
        self.validate_task()?;
        // Support cells: inside the outline, pressure feasible.
        SupportCells::grid(self)
    }

    /// `v` at `field` must be positive and finite.
    fn positive(&self, field: &str, v: f64) -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.err(field, format!("must be a positive finite number, got {v}")))
        }
    }

    /// `v` at `field` must be non-negative and finite.
    fn non_negative(&self, field: &str, v: f64) -> Result<()> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("must be a non-negative finite number, got {v}"),
            ))
        }
    }

    /// Every item of `v` at `field` must be finite.
    fn finite(&self, field: &str, v: &[f64]) -> Result<()> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(self.err(field, format!("must be finite, got {v:?}")))
        }
    }

    /// `object`: mass, finger friction and the outline (see [`Scenario::outline_polygon`]).
    fn validate_object(&self) -> Result<()> {
        let o = &self.object;
        self.positive("object.mass", o.mass)?;
        self.non_negative("object.finger_friction", o.finger_friction)?;
        self.outline_polygon()?;
        Ok(())
    }

    /// `object.support`: the regions, the cell pitch and the two mu fields (the cells
    /// themselves are built last, by [`Scenario::validate`]).
    fn validate_support(&self) -> Result<()> {
        let s = &self.object.support;
        if s.regions.is_empty() {
            return Err(self.err(
                "object.support.regions",
                "at least one support region is required, got an empty list".into(),
            ));
        }
        for (i, r) in s.regions.iter().enumerate() {
            self.validate_region(i, r)?;
        }
        self.positive("object.support.cell_pitch", s.cell_pitch)?;
        if s.cell_pitch > 0.02 || s.cell_pitch < 0.0005 {
            return Err(self.err(
                "object.support.cell_pitch",
                format!("must be within [0.0005, 0.02] m, got {}", s.cell_pitch),
            ));
        }
        for (f, m) in [
            ("object.support.imperfection", &s.imperfection),
            ("object.support.per_push", &s.per_push),
        ] {
            self.validate_mu_field(f, m)?;
        }
        Ok(())
    }

    /// Support region `i`: its mu and its shape.
    fn validate_region(&self, i: usize, r: &SupportRegion) -> Result<()> {
        self.positive(&format!("object.support.regions[{i}].mu"), r.mu)?;
        match &r.shape {
            RegionShape::Footprint => {}
            RegionShape::Circle { center, radius } => {
                self.finite(
                    &format!("object.support.regions[{i}].shape.circle.center"),
                    center,
                )?;
                self.positive(
                    &format!("object.support.regions[{i}].shape.circle.radius"),
                    *radius,
                )?;
            }
            RegionShape::Rectangle { min, max } => {
                self.finite(
                    &format!("object.support.regions[{i}].shape.rectangle.min"),
                    min,
                )?;
                self.finite(
                    &format!("object.support.regions[{i}].shape.rectangle.max"),
                    max,
                )?;
                if !(max[0] > min[0] && max[1] > min[1]) {
                    return Err(self.err(
                        &format!("object.support.regions[{i}].shape.rectangle"),
                        format!("max {max:?} must exceed min {min:?} in both axes"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The mu field `m` at field path `f`.
    fn validate_mu_field(&self, f: &str, m: &MuField) -> Result<()> {
        self.non_negative(&format!("{f}.amplitude"), m.amplitude)?;
        if m.amplitude > 1.0 {
            return Err(self.err(
                &format!("{f}.amplitude"),
                format!("must be ≤ 1 (relative std of mu), got {}", m.amplitude),
            ));
        }
        self.positive(&format!("{f}.wavelength"), m.wavelength)?;
        if m.modes == 0 || m.modes > 64 {
            return Err(self.err(
                &format!("{f}.modes"),
                format!("must be within 1..=64, got {}", m.modes),
            ));
        }
        Ok(())
    }

    /// `finger`: the arm's geometry and joint ranges, the tip, the servo and the encoders.
    fn validate_finger(&self) -> Result<()> {
        let f = &self.finger;
        self.finite("finger.base", &f.base)?;
        self.finite("finger.home", &f.home)?;
        for (i, l) in f.link_lengths.iter().enumerate() {
            self.positive(&format!("finger.link_lengths[{i}]"), *l)?;
        }
        for (n, lim) in [
            ("finger.shoulder_limits", f.shoulder_limits),
            ("finger.elbow_limits", f.elbow_limits),
        ] {
            self.finite(n, &lim)?;
            if lim[0] >= lim[1] {
                return Err(self.err(n, format!("min must be below max, got {lim:?}")));
            }
        }
        if f.elbow_limits[0] < -PI || f.elbow_limits[1] > 0.0 || f.elbow_limits[1] > -0.05 {
            return Err(self.err("finger.elbow_limits", format!("must lie within [-π, -0.05] (elbow-right, away from the straight-arm singularity), got {:?}", f.elbow_limits)));
        }
        self.positive("finger.tip_radius", f.tip_radius)?;
        self.positive("finger.tip_mass", f.tip_mass)?;
        self.positive("finger.stiffness", f.stiffness)?;
        self.non_negative("finger.damping", f.damping)?;
        for i in 0..2 {
            self.positive(&format!("finger.torque_limits[{i}]"), f.torque_limits[i])?;
        }
        if f.encoder_counts < 64 {
            return Err(self.err(
                "finger.encoder_counts",
                format!("must be at least 64, got {}", f.encoder_counts),
            ));
        }
        self.positive("finger.velocity_filter_hz", f.velocity_filter_hz)?;
        self.non_negative("finger.accel_noise", f.accel_noise)?;
        Ok(())
    }

    /// `push`: distances, speeds and the contact thresholds of the primitive.
    fn validate_push(&self) -> Result<()> {
        let p = &self.push;
        self.positive("push.lineup_distance", p.lineup_distance)?;
        self.positive("push.speed", p.speed)?;
        self.positive("push.retract_speed", p.retract_speed)?;
        self.non_negative("push.retract_distance", p.retract_distance)?;
        self.positive("push.transit_speed", p.transit_speed)?;
        self.positive("push.simulated_approach", p.simulated_approach)?;
        if p.simulated_approach > p.lineup_distance {
            return Err(self.err(
                "push.simulated_approach",
                format!(
                    "must not exceed push.lineup_distance ({}), got {}",
                    p.lineup_distance, p.simulated_approach
                ),
            ));
        }
        self.positive("push.contact_accel", p.contact_accel)?;
        self.positive("push.contact_proximity", p.contact_proximity)?;
        self.non_negative("push.contact_search", p.contact_search)?;
        Ok(())
    }

    /// `sensors`: the proximity sensor's noise, range, beam and dropouts.
    fn validate_sensors(&self) -> Result<()> {
        let se = &self.sensors;
        self.non_negative("sensors.proximity_noise", se.proximity_noise)?;
        self.non_negative("sensors.proximity_noise_bound", se.proximity_noise_bound)?;
        self.positive("sensors.proximity_range", se.proximity_range)?;
        self.non_negative("sensors.proximity_beam", se.proximity_beam)?;
        if se.proximity_beam > 1.0 {
            return Err(self.err(
                "sensors.proximity_beam",
                format!("must be at most 1 rad, got {}", se.proximity_beam),
            ));
        }
        self.positive("sensors.grazing_angle", se.grazing_angle)?;
        self.non_negative("sensors.corner_radius", se.corner_radius)?;
        if !(0.0..0.5).contains(&se.dropout_rate) {
            return Err(self.err(
                "sensors.dropout_rate",
                format!("must be within [0, 0.5), got {}", se.dropout_rate),
            ));
        }
        Ok(())
    }

    /// `perception`: its own ranges (as scenario errors), and a standoff the proximity sensor
    /// reaches.
    fn validate_perception(&self) -> Result<()> {
        let pc = &self.perception;
        let se = &self.sensors;
        pc.validate("perception.").map_err(|e| match e {
            PmetError::InvalidArgument {
                field,
                value,
                reason,
            } => self.err(&field, format!("{reason}, got {value}")),
            e => e,
        })?;
        if pc.standoff + 0.002 > se.proximity_range {
            return Err(self.err(
                "perception.standoff",
                format!(
                    "must be at least 2 mm inside sensors.proximity_range ({}), got {}",
                    se.proximity_range, pc.standoff
                ),
            ));
        }
        Ok(())
    }

    /// `physics`: the tick, the friction regularisation, the contact model and the solver.
    fn validate_physics(&self) -> Result<()> {
        let ph = &self.physics;
        self.positive("physics.control_dt", ph.control_dt)?;
        if ph.control_dt > 0.005 {
            return Err(self.err(
                "physics.control_dt",
                format!("must be at most 0.005 s, got {}", ph.control_dt),
            ));
        }
        self.positive("physics.friction_epsilon", ph.friction_epsilon)?;
        // below this ε² underflows and a cell at rest would divide 0 by 0
        if ph.friction_epsilon < 1e-12 {
            return Err(self.err(
                "physics.friction_epsilon",
                format!("must be at least 1e-12 m/s, got {}", ph.friction_epsilon),
            ));
        }
        self.positive("physics.gravity", ph.gravity)?;
        self.positive("physics.contact_frequency", ph.contact_frequency)?;
        self.positive("physics.contact_prediction", ph.contact_prediction)?;
        self.non_negative("physics.contact_damping_ratio", ph.contact_damping_ratio)?;
        if ph.solver_iterations == 0 {
            return Err(self.err(
                "physics.solver_iterations",
                "must be at least 1, got 0".into(),
            ));
        }
        if ph.min_substeps == 0 || ph.min_substeps > 64 {
            return Err(self.err(
                "physics.min_substeps",
                format!("must be within 1..=64, got {}", ph.min_substeps),
            ));
        }
        Ok(())
    }

    /// `table`: a non-empty workspace rectangle.
    fn validate_table(&self) -> Result<()> {
        let t = &self.table;
        self.finite("table.workspace_min", &t.workspace_min)?;
        self.finite("table.workspace_max", &t.workspace_max)?;
        if !(t.workspace_max[0] > t.workspace_min[0] && t.workspace_max[1] > t.workspace_min[1]) {
            return Err(self.err(
                "table",
                format!(
                    "workspace_max {:?} must exceed workspace_min {:?}",
                    t.workspace_max, t.workspace_min
                ),
            ));
        }
        Ok(())
    }

    /// `task`: the start distribution, the goal region and the tolerance.
    fn validate_task(&self) -> Result<()> {
        let k = &self.task;
        self.finite("task.start_pose", &k.start_pose)?;
        for (i, v) in k.start_spread.iter().enumerate() {
            self.non_negative(&format!("task.start_spread[{i}]"), *v)?;
        }
        self.finite("task.goal_center", &k.goal_center)?;
        self.positive("task.goal_size", k.goal_size)?;
        self.finite("task.goal_angle", &[k.goal_angle])?;
        self.non_negative("task.goal_angle_range", k.goal_angle_range)?;
        self.positive("task.tolerance", k.tolerance)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::{PushTask, ResetOptions, TaskSettings};
    use crate::Sim;

    /// A task validates its scenario once: every trial's simulation shares the one
    /// validation (and its support cells), through new trials and reseeds.
    #[test]
    fn a_tasks_trials_share_one_validation() {
        let sc = Scenario::load("peanut-sticky-small").unwrap();
        let mut task = PushTask::new(sc, TaskSettings::default()).unwrap();
        task.reset(Some(0), &ResetOptions::default()).unwrap();
        let first = task.sim().unwrap().valid_scenario().clone();
        for seed in [1, 2] {
            task.reset(Some(seed), &ResetOptions::default()).unwrap();
            assert!(first.shares(task.sim().unwrap().valid_scenario()));
        }
        let other = ValidScenario::new(first.scenario().clone()).unwrap();
        assert!(!first.shares(&other) && first == other);
    }

    /// A table's cells from the kept seed-free grid are those built from scratch for its
    /// seed: the grid, then that seed's imperfection.
    #[test]
    fn a_tables_cells_are_the_validations_grid_with_its_seeds_imperfection() {
        let sc = Scenario::load("peanut-sticky-small").unwrap();
        assert!(sc.object.support.imperfection.amplitude > 0.0);
        let valid = ValidScenario::new(sc.clone()).unwrap();
        for seed in [0, 7, 123_456_789] {
            let sim = Sim::from_valid(valid.clone(), seed).unwrap();
            assert_eq!(sim.model().cells, SupportCells::build(&sc, seed).unwrap());
        }
        let (a, b) = (
            Sim::from_valid(valid.clone(), 7).unwrap(),
            Sim::from_valid(valid, 8).unwrap(),
        );
        assert_ne!(a.model().cells.mu, b.model().cells.mu);
    }
}
