//! Scenario files: the object (outline, mass, support friction), the finger, the physics
//! settings, the table and the task. One JSON file per scenario under `scenarios/`; the shipped
//! ones are compiled into the library so they travel with the wheel.
//!
//! All quantities are SI (metres, kilograms, seconds, radians). Unknown fields are rejected with
//! the field's dotted path; [`Scenario::validate`] checks every value against its range.

use crate::error::{PmetError, Result};
use crate::geometry::{sample_arcs, v2, Arc, Polygon, Pose, V2};
use crate::rng::Stream;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Spacing of the dense outline polygon used for collision and sensing: 1 mm.
pub const OUTLINE_SPACING: f64 = 0.001;
/// Smallest radius of curvature allowed on an outline: 10 mm (the proximity sensor cannot read
/// sharper corners).
pub const MIN_CURVATURE_RADIUS: f64 = 0.010;

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (the file stem for shipped scenarios).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// The pushed object.
    pub object: ObjectConfig,
    /// The 2-link finger.
    #[serde(default)]
    pub finger: FingerConfig,
    /// Push primitive settings.
    #[serde(default)]
    pub push: PushConfig,
    /// Sensors on the fingertip.
    #[serde(default)]
    pub sensors: SensorConfig,
    /// Contour tracing, shape fit and localization.
    #[serde(default)]
    pub perception: crate::perception::PerceptionConfig,
    /// Physics settings.
    #[serde(default)]
    pub physics: PhysicsConfig,
    /// Table and workspace.
    #[serde(default)]
    pub table: TableConfig,
    /// Start distribution, goal region and success tolerance.
    #[serde(default)]
    pub task: TaskConfig,
}

/// The object: outline, mass and support.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectConfig {
    /// Closed outline in the *outline frame* (the frame the numbers are written in). The body
    /// frame used everywhere else has its origin at the centre of mass (the area centroid, the
    /// object being a uniform lamina) and axes parallel to the outline frame.
    pub outline: Outline,
    /// Mass, kg. Must be positive. No default.
    pub mass: f64,
    /// Support-friction distribution.
    pub support: SupportConfig,
    /// Finger–object Coulomb friction coefficient (dimensionless). Default 0.2.
    #[serde(default = "d_finger_friction")]
    pub finger_friction: f64,
}
fn d_finger_friction() -> f64 {
    0.2
}

/// A closed outline. All forms must be closed, simple, and have radii of curvature ≥ 10 mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Outline {
    /// A circle centred at the origin. `radius` in m.
    Circle {
        /// Radius, m.
        radius: f64,
    },
    /// An ellipse centred at the origin, axes along x and y. `semi_axes` = [a, b] in m.
    Ellipse {
        /// Semi-axes [a along x, b along y], m.
        semi_axes: [f64; 2],
    },
    /// Two circular lobes on the x axis joined by concave fillet arcs (the paper's peanut).
    Peanut {
        /// Radius of the lobe at negative x, m.
        left_radius: f64,
        /// Radius of the lobe at positive x, m.
        right_radius: f64,
        /// Distance between the lobe centres, m (lobes at ±distance/2).
        distance: f64,
        /// Radius of the concave waist fillets, m (≥ 10 mm).
        waist_radius: f64,
    },
    /// A bean: a band of width 2·`end_radius` bent along a circle of radius `spine_radius`
    /// centred at the origin, spanning ±`half_angle` about +y, with round ends.
    Kidney {
        /// Radius of the band's centre line, m.
        spine_radius: f64,
        /// Half width of the band and radius of the round ends, m.
        end_radius: f64,
        /// Half the angle the band spans, rad.
        half_angle: f64,
    },
    /// An explicit closed polygon: `points` as [[x, y], ...] in m, the last point equal to the
    /// first. It is resampled at 1 mm; sharp corners are rejected by the curvature check.
    Polygon {
        /// Vertices, m; first == last.
        points: Vec<[f64; 2]>,
    },
}

/// Support friction: where the object touches the table and how hard it grips.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportConfig {
    /// Support regions in the outline frame, applied in order: a cell takes the coefficient of
    /// the last region that contains it. At least one region.
    pub regions: Vec<SupportRegion>,
    /// Pitch of the square grid of support cells, m. Default 0.004 (4 mm).
    #[serde(default = "d_cell_pitch")]
    pub cell_pitch: f64,
    /// How the weight is spread over the cells. Default `balanced`.
    #[serde(default)]
    pub pressure: PressureModel,
    /// Seeded spatial variation of mu over the support (surface imperfection, dirt), drawn once
    /// per seed. Default: none.
    #[serde(default)]
    pub imperfection: MuField,
    /// Per-push variation of mu (non-repeatability of the contact), drawn afresh for every
    /// push. Default: none.
    #[serde(default)]
    pub per_push: MuField,
}
fn d_cell_pitch() -> f64 {
    0.004
}

/// A region of the footprint with its own friction coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportRegion {
    /// Where.
    pub shape: RegionShape,
    /// Object–table Coulomb friction coefficient in this region (dimensionless, > 0).
    pub mu: f64,
    /// Optional label, e.g. "sticky foot".
    #[serde(default)]
    pub label: String,
}

/// Shape of a support region (outline frame, metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RegionShape {
    /// The whole outline.
    Footprint,
    /// A disc.
    Circle {
        /// Centre [x, y], m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
    /// An axis-aligned rectangle.
    Rectangle {
        /// Lower-left corner [x, y], m.
        min: [f64; 2],
        /// Upper-right corner [x, y], m.
        max: [f64; 2],
    },
}

/// Normal-pressure model over the support cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressureModel {
    /// Affine pressure p(r) = a + b·r (a rigid object on a uniformly elastic table), solved so
    /// that the centre of pressure lies under the centre of mass (static equilibrium). Rejected
    /// if any cell would need negative pressure.
    #[default]
    Balanced,
    /// Equal pressure on every cell (the centre of pressure is then the cells' centroid).
    Uniform,
}

/// A smooth random field that multiplies mu: `mu · max(0.05, 1 + amplitude · n(r))`, where n is a
/// unit-variance sum of `modes` random plane waves of wavelength `wavelength`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuField {
    /// Relative standard deviation of mu (dimensionless, ≥ 0). Default 0 (no variation).
    #[serde(default)]
    pub amplitude: f64,
    /// Wavelength of the variation, m. Default 0.02.
    #[serde(default = "d_wavelength")]
    pub wavelength: f64,
    /// Number of plane waves summed. Default 8.
    #[serde(default = "d_modes")]
    pub modes: u32,
}
fn d_wavelength() -> f64 {
    0.02
}
fn d_modes() -> u32 {
    8
}
impl Default for MuField {
    fn default() -> Self {
        MuField {
            amplitude: 0.0,
            wavelength: d_wavelength(),
            modes: d_modes(),
        }
    }
}

/// The 2-link planar finger (the last two joints of a PHANTOM on its side) and its servo.
///
/// The arm's inertia is lumped into an isotropic tip mass. The servo is a Cartesian impedance
/// controller as on the PHANTOM (tip position from the encoders, τ = Jᵀ F, motor torque
/// limits), so the tip has finite stiffness and overshoots when a push stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FingerConfig {
    /// Shoulder position in the table frame, m. Default [0, -0.32].
    pub base: [f64; 2],
    /// Link lengths [upper, fore], m. Default [0.25, 0.25].
    pub link_lengths: [f64; 2],
    /// Shoulder joint range [min, max], rad (absolute angle of link 1 from +x). Default [0.2, 2.94].
    pub shoulder_limits: [f64; 2],
    /// Elbow joint range [min, max], rad (relative angle; negative = elbow right). Default
    /// [-2.8, -0.25].
    pub elbow_limits: [f64; 2],
    /// Fingertip disc radius, m. Default 0.006.
    pub tip_radius: f64,
    /// Effective (lumped) moving mass at the tip, kg. Default 0.06.
    pub tip_mass: f64,
    /// Servo stiffness at the tip, N/m. Default 1500.
    pub stiffness: f64,
    /// Servo damping at the tip, N·s/m. Default 12.
    pub damping: f64,
    /// Motor torque limits [shoulder, elbow], N·m. Default [2.0, 2.0].
    pub torque_limits: [f64; 2],
    /// Encoder counts per joint revolution (after the cable reduction). Default 262144.
    pub encoder_counts: u32,
    /// Cut-off of the first-order filter on the encoder-differenced velocity, Hz. Default 50.
    pub velocity_filter_hz: f64,
    /// Accelerometer noise, standard deviation, m/s². Default 0.05.
    pub accel_noise: f64,
    /// Where the finger waits between pushes, table frame, m. Default [0, -0.14].
    pub home: [f64; 2],
}
impl Default for FingerConfig {
    fn default() -> Self {
        FingerConfig {
            base: [0.0, -0.32],
            link_lengths: [0.25, 0.25],
            shoulder_limits: [0.2, 2.94],
            elbow_limits: [-2.8, -0.25],
            tip_radius: 0.006,
            tip_mass: 0.06,
            stiffness: 1500.0,
            damping: 12.0,
            torque_limits: [2.0, 2.0],
            encoder_counts: 262_144,
            velocity_filter_hz: 50.0,
            accel_noise: 0.05,
            home: [0.0, -0.14],
        }
    }
}

/// Fingertip sensors (the accelerometer's noise is in [`FingerConfig::accel_noise`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Proximity sensor noise, standard deviation, m. Default 0.0008.
    pub proximity_noise: f64,
    /// Proximity noise is truncated at ± this, m. Default 0.003 (the paper's "up to 3 mm").
    pub proximity_noise_bound: f64,
    /// Proximity sensor range from the tip surface, m. Default 0.04.
    pub proximity_range: f64,
    /// Half-angle of the proximity beam around the sensor axis, rad. Default 0.26 (15°).
    pub proximity_beam: f64,
    /// A beam ray meeting the surface further than this from its normal gets no return
    /// (grazing incidence), rad. Default 1.2 (69°).
    pub grazing_angle: f64,
    /// Surfaces with a radius of curvature below this give no reliable return (corners), m.
    /// Default 0.010.
    pub corner_radius: f64,
    /// Probability that a reading drops out for no geometric reason. Default 0.01.
    pub dropout_rate: f64,
}
impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            proximity_noise: 0.0008,
            proximity_noise_bound: 0.003,
            proximity_range: 0.04,
            proximity_beam: 0.26,
            grazing_angle: 1.2,
            corner_radius: 0.010,
            dropout_rate: 0.01,
        }
    }
}

/// The push primitive (paper section III).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushConfig {
    /// Line-up distance from the object along the push line, m. Default 0.020.
    pub lineup_distance: f64,
    /// Approach and push speed, m/s. Default 0.020.
    pub speed: f64,
    /// Retract speed, m/s. Default 0.050.
    pub retract_speed: f64,
    /// Retract distance after the push, m. Default 0.010.
    pub retract_distance: f64,
    /// Transit speed between pushes (contact-free, not simulated), m/s. Default 0.15.
    pub transit_speed: f64,
    /// Distance before predicted contact where the simulated approach begins, m. Default 0.002.
    pub simulated_approach: f64,
    /// Accelerometer threshold for contact, m/s². Default 2.5: at the default tick it lies
    /// between the largest reading of the approach before contact (finger servo and noise) and
    /// the impact peaks, so contact is felt on impact and never before (`tests/test_sim.py`
    /// checks this; the readings are in docs/design.md#7-design-decisions). The peak falls as
    /// the tick grows (the same velocity change over a longer tick), so a longer tick may need
    /// a lower threshold.
    pub contact_accel: f64,
    /// Proximity reading below which contact is confirmed, m. Default 0.002.
    pub contact_proximity: f64,
    /// Extra travel past the line-up distance searched for contact before giving up, m.
    /// Default 0.010.
    pub contact_search: f64,
}
impl Default for PushConfig {
    fn default() -> Self {
        PushConfig {
            lineup_distance: 0.020,
            speed: 0.020,
            retract_speed: 0.050,
            retract_distance: 0.010,
            transit_speed: 0.15,
            simulated_approach: 0.002,
            contact_accel: 2.5,
            contact_proximity: 0.002,
            contact_search: 0.010,
        }
    }
}

/// Physics settings (rapier2d and the support-friction model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Control tick (servo, sensors, friction update), s. Default 0.0025: pushes end as they do
    /// with a much shorter tick (the tick check of `pmet bench`, against a 0.5 ms tick with four
    /// solver iterations), with far fewer ticks per simulated second. Longer ticks lose: on
    /// tables of higher mean μ the substep rule of [`Self::min_substeps`] then splits each tick
    /// in two (the sticky-foot tables take two at 2.5 ms already). Figures:
    /// docs/physics-validation.md#the-tick-check and docs/design.md#7-design-decisions.
    pub control_dt: f64,
    /// Regularisation speed ε of the Coulomb friction, m/s (at least 1e-12). Default 1e-5.
    pub friction_epsilon: f64,
    /// Gravity for the normal load, m/s². Default 9.81.
    pub gravity: f64,
    /// Contact softness natural frequency, Hz. Default 480: a softer contact (the 120 Hz first
    /// planned) lets a finger sliding along a curved outline drift off the quasi-static
    /// reference of `tests/test_oracle.py`; at 480 Hz it stays well within the test's bound
    /// (docs/physics-validation.md#agreement-with-the-quasi-static-reference).
    pub contact_frequency: f64,
    /// Contact softness damping ratio. Default 10 (rapier's).
    pub contact_damping_ratio: f64,
    /// rapier solver iterations (its internal substeps) per physics step. Default 1: at the
    /// default tick one iteration agrees with the quasi-static reference of
    /// `tests/test_oracle.py` and with the tick check's reference as well as four do, and its
    /// rapier step is markedly cheaper (docs/design.md#7-design-decisions,
    /// docs/physics-validation.md).
    pub solver_iterations: u32,
    /// Lower bound on physics substeps per control tick. Default 1; the primitive uses
    /// max(this, ceil(2·dt·mu_mean·g / speed)).
    pub min_substeps: u32,
    /// Speculative contact distance (rapier's prediction distance), m. Default 0.0002: four
    /// ticks of travel at the 20 mm/s push speed; under one tick's travel at the finger's speed
    /// a contact is met before it is predicted. rapier's default (2 cm) makes the fingertip
    /// ball meet tens of 1 mm outline segments per step with per-segment contacts (see
    /// `finger_contact`). With the single contact the distance hardly changes the cost, and
    /// shorter distances pass the tick check as well (`pmet bench` runs 0.1, 0.05 and 0.03 mm;
    /// docs/design.md#7-design-decisions, docs/physics-validation.md#the-tick-check).
    pub contact_prediction: f64,
    /// How the fingertip meets the outline. Default `single`: one contact at the outline's
    /// closest point (see `pmet_env::physics::contact`), wherever a disc of radius `finger.tip_radius` +
    /// `contact_prediction` can touch the outline in one place only (no concave pocket of a
    /// smaller radius, no narrower gap); other outlines fall back to `per_segment`.
    /// `per_segment` is parry's default for a ball on a polyline: a contact for every outline
    /// segment within `contact_prediction` (several per step for one physical contact, each
    /// paid for by the island solver), so a push costs markedly more
    /// (docs/performance.md#a-push).
    pub finger_contact: FingerContact,
}

/// See [`PhysicsConfig::finger_contact`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FingerContact {
    /// One contact at the closest point of the outline, where the outline admits it.
    #[default]
    Single,
    /// parry's composite-shape contacts: one per outline segment near the fingertip.
    PerSegment,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            control_dt: 0.0025,
            friction_epsilon: 1e-5,
            gravity: 9.81,
            contact_frequency: 480.0,
            contact_damping_ratio: 10.0,
            solver_iterations: 1,
            min_substeps: 1,
            contact_prediction: 0.0002,
            finger_contact: FingerContact::Single,
        }
    }
}

/// The table: the rectangle where the object and the finger may be.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableConfig {
    /// Lower-left corner of the workspace, m. Default [-0.15, -0.15].
    pub workspace_min: [f64; 2],
    /// Upper-right corner of the workspace, m. Default [0.15, 0.15].
    pub workspace_max: [f64; 2],
}
impl Default for TableConfig {
    fn default() -> Self {
        TableConfig {
            workspace_min: [-0.15, -0.15],
            workspace_max: [0.15, 0.15],
        }
    }
}

/// Start distribution, goal region and tolerance (used by the task layer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Mean start pose of the body frame [x, y, theta] (m, m, rad). Default [0, 0, 0].
    pub start_pose: [f64; 3],
    /// Uniform half-ranges around the start pose [x, y, theta]. Default [0.02, 0.02, 0.3].
    pub start_spread: [f64; 3],
    /// Centre of the goal square, m. Default [0, 0].
    pub goal_center: [f64; 2],
    /// Side of the goal square, m. Default 0.04.
    pub goal_size: f64,
    /// Centre of the goal orientation range, rad. Default 0.
    pub goal_angle: f64,
    /// Width of the goal orientation range, rad. Default π/2.
    pub goal_angle_range: f64,
    /// Success tolerance on every control point, m. Default 0.001.
    pub tolerance: f64,
}
impl TaskConfig {
    /// A start pose drawn uniformly within `start_pose ± start_spread` (x, y, then θ from `rng`).
    pub fn draw_start(&self, rng: &mut Stream) -> Pose {
        let (p, d) = (self.start_pose, self.start_spread);
        Pose::new(
            p[0] + rng.range(-1.0, 1.0) * d[0],
            p[1] + rng.range(-1.0, 1.0) * d[1],
            p[2] + rng.range(-1.0, 1.0) * d[2],
        )
    }
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            start_pose: [0.0, 0.0, 0.0],
            start_spread: [0.02, 0.02, 0.3],
            goal_center: [0.0, 0.0],
            goal_size: 0.04,
            goal_angle: 0.0,
            goal_angle_range: FRAC_PI_2,
            tolerance: 0.001,
        }
    }
}

macro_rules! shipped {
    ($($name:literal),* $(,)?) => {
        /// Names and JSON text of the scenarios shipped with pmet.
        pub const SHIPPED: &[(&str, &str)] = &[
            $(($name, include_str!(concat!("../../scenarios/", $name, ".json")))),*
        ];
    };
}
shipped!(
    "peanut",
    "peanut-sticky-small",
    "peanut-sticky-large",
    "kidney",
    "disc",
    "ellipse",
);

impl Scenario {
    /// Names of the shipped scenarios.
    pub fn shipped_names() -> Vec<&'static str> {
        SHIPPED.iter().map(|(n, _)| *n).collect()
    }

    /// A shipped scenario by name, or a JSON file by path.
    pub fn load(name_or_path: &str) -> Result<Scenario> {
        if let Some((_, text)) = SHIPPED.iter().find(|(n, _)| *n == name_or_path) {
            return Scenario::from_json(text, name_or_path);
        }
        match std::fs::read_to_string(name_or_path) {
            Ok(text) => Scenario::from_json(&text, name_or_path),
            Err(e) => Err(PmetError::UnknownScenario {
                name: name_or_path.to_string(),
                known: Scenario::shipped_names().join(", "),
                reason: e.to_string(),
            }),
        }
    }

    /// Parse and validate JSON text; `origin` names the source in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Scenario> {
        let sc = Scenario::parse(&mut serde_json::Deserializer::from_str(text), origin)?;
        sc.validate()?;
        Ok(sc)
    }

    /// Read the fields from any serde deserializer (JSON text, a Python dict), *without* the
    /// range and geometry checks of [`Scenario::validate`], which the caller must run before
    /// using it. A field that is missing gets its default; a bad or unknown one is a
    /// [`PmetError::Scenario`] naming its path, with `origin` naming the source.
    pub fn parse<'de, D: serde::Deserializer<'de>>(de: D, origin: &str) -> Result<Scenario> {
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            PmetError::Scenario {
                scenario: origin.to_string(),
                field: path,
                message: inner.to_string(),
            }
        })
    }

    /// Serialise to pretty JSON (all defaults written out).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("scenario serialises")
    }

    fn err(&self, field: &str, message: String) -> PmetError {
        PmetError::Scenario {
            scenario: self.name.clone(),
            field: field.to_string(),
            message,
        }
    }

    /// Check every value against its range, and the outline and support geometry.
    pub fn validate(&self) -> Result<()> {
        let pos = |f: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.err(f, format!("must be a positive finite number, got {v}")))
            }
        };
        let nonneg = |f: &str, v: f64| -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(self.err(f, format!("must be a non-negative finite number, got {v}")))
            }
        };
        let finite = |f: &str, v: &[f64]| -> Result<()> {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(self.err(f, format!("must be finite, got {v:?}")))
            }
        };
        let o = &self.object;
        pos("object.mass", o.mass)?;
        nonneg("object.finger_friction", o.finger_friction)?;
        self.outline_polygon()?;
        let s = &o.support;
        if s.regions.is_empty() {
            return Err(self.err(
                "object.support.regions",
                "at least one support region is required, got an empty list".into(),
            ));
        }
        for (i, r) in s.regions.iter().enumerate() {
            pos(&format!("object.support.regions[{i}].mu"), r.mu)?;
            match &r.shape {
                RegionShape::Footprint => {}
                RegionShape::Circle { center, radius } => {
                    finite(
                        &format!("object.support.regions[{i}].shape.circle.center"),
                        center,
                    )?;
                    pos(
                        &format!("object.support.regions[{i}].shape.circle.radius"),
                        *radius,
                    )?;
                }
                RegionShape::Rectangle { min, max } => {
                    finite(
                        &format!("object.support.regions[{i}].shape.rectangle.min"),
                        min,
                    )?;
                    finite(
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
        }
        pos("object.support.cell_pitch", s.cell_pitch)?;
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
            nonneg(&format!("{f}.amplitude"), m.amplitude)?;
            if m.amplitude > 1.0 {
                return Err(self.err(
                    &format!("{f}.amplitude"),
                    format!("must be ≤ 1 (relative std of mu), got {}", m.amplitude),
                ));
            }
            pos(&format!("{f}.wavelength"), m.wavelength)?;
            if m.modes == 0 || m.modes > 64 {
                return Err(self.err(
                    &format!("{f}.modes"),
                    format!("must be within 1..=64, got {}", m.modes),
                ));
            }
        }
        let f = &self.finger;
        finite("finger.base", &f.base)?;
        finite("finger.home", &f.home)?;
        for (i, l) in f.link_lengths.iter().enumerate() {
            pos(&format!("finger.link_lengths[{i}]"), *l)?;
        }
        for (n, lim) in [
            ("finger.shoulder_limits", f.shoulder_limits),
            ("finger.elbow_limits", f.elbow_limits),
        ] {
            finite(n, &lim)?;
            if lim[0] >= lim[1] {
                return Err(self.err(n, format!("min must be below max, got {lim:?}")));
            }
        }
        if f.elbow_limits[0] < -PI || f.elbow_limits[1] > 0.0 || f.elbow_limits[1] > -0.05 {
            return Err(self.err("finger.elbow_limits", format!("must lie within [-π, -0.05] (elbow-right, away from the straight-arm singularity), got {:?}", f.elbow_limits)));
        }
        pos("finger.tip_radius", f.tip_radius)?;
        pos("finger.tip_mass", f.tip_mass)?;
        pos("finger.stiffness", f.stiffness)?;
        nonneg("finger.damping", f.damping)?;
        for i in 0..2 {
            pos(&format!("finger.torque_limits[{i}]"), f.torque_limits[i])?;
        }
        if f.encoder_counts < 64 {
            return Err(self.err(
                "finger.encoder_counts",
                format!("must be at least 64, got {}", f.encoder_counts),
            ));
        }
        pos("finger.velocity_filter_hz", f.velocity_filter_hz)?;
        nonneg("finger.accel_noise", f.accel_noise)?;
        let p = &self.push;
        pos("push.lineup_distance", p.lineup_distance)?;
        pos("push.speed", p.speed)?;
        pos("push.retract_speed", p.retract_speed)?;
        nonneg("push.retract_distance", p.retract_distance)?;
        pos("push.transit_speed", p.transit_speed)?;
        pos("push.simulated_approach", p.simulated_approach)?;
        if p.simulated_approach > p.lineup_distance {
            return Err(self.err(
                "push.simulated_approach",
                format!(
                    "must not exceed push.lineup_distance ({}), got {}",
                    p.lineup_distance, p.simulated_approach
                ),
            ));
        }
        pos("push.contact_accel", p.contact_accel)?;
        pos("push.contact_proximity", p.contact_proximity)?;
        nonneg("push.contact_search", p.contact_search)?;
        let se = &self.sensors;
        nonneg("sensors.proximity_noise", se.proximity_noise)?;
        nonneg("sensors.proximity_noise_bound", se.proximity_noise_bound)?;
        pos("sensors.proximity_range", se.proximity_range)?;
        nonneg("sensors.proximity_beam", se.proximity_beam)?;
        if se.proximity_beam > 1.0 {
            return Err(self.err(
                "sensors.proximity_beam",
                format!("must be at most 1 rad, got {}", se.proximity_beam),
            ));
        }
        pos("sensors.grazing_angle", se.grazing_angle)?;
        nonneg("sensors.corner_radius", se.corner_radius)?;
        if !(0.0..0.5).contains(&se.dropout_rate) {
            return Err(self.err(
                "sensors.dropout_rate",
                format!("must be within [0, 0.5), got {}", se.dropout_rate),
            ));
        }
        let pc = &self.perception;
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
        let ph = &self.physics;
        pos("physics.control_dt", ph.control_dt)?;
        if ph.control_dt > 0.005 {
            return Err(self.err(
                "physics.control_dt",
                format!("must be at most 0.005 s, got {}", ph.control_dt),
            ));
        }
        pos("physics.friction_epsilon", ph.friction_epsilon)?;
        // below this ε² underflows and a cell at rest would divide 0 by 0
        if ph.friction_epsilon < 1e-12 {
            return Err(self.err(
                "physics.friction_epsilon",
                format!("must be at least 1e-12 m/s, got {}", ph.friction_epsilon),
            ));
        }
        pos("physics.gravity", ph.gravity)?;
        pos("physics.contact_frequency", ph.contact_frequency)?;
        pos("physics.contact_prediction", ph.contact_prediction)?;
        nonneg("physics.contact_damping_ratio", ph.contact_damping_ratio)?;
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
        let t = &self.table;
        finite("table.workspace_min", &t.workspace_min)?;
        finite("table.workspace_max", &t.workspace_max)?;
        if !(t.workspace_max[0] > t.workspace_min[0] && t.workspace_max[1] > t.workspace_min[1]) {
            return Err(self.err(
                "table",
                format!(
                    "workspace_max {:?} must exceed workspace_min {:?}",
                    t.workspace_max, t.workspace_min
                ),
            ));
        }
        let k = &self.task;
        finite("task.start_pose", &k.start_pose)?;
        for (i, v) in k.start_spread.iter().enumerate() {
            nonneg(&format!("task.start_spread[{i}]"), *v)?;
        }
        finite("task.goal_center", &k.goal_center)?;
        pos("task.goal_size", k.goal_size)?;
        finite("task.goal_angle", &[k.goal_angle])?;
        nonneg("task.goal_angle_range", k.goal_angle_range)?;
        pos("task.tolerance", k.tolerance)?;
        // Support cells: inside the outline, pressure feasible.
        crate::physics::support::SupportCells::build(self, 0)?;
        Ok(())
    }

    /// The dense outline (1 mm spacing) in the outline frame, validated: closed, simple,
    /// radii of curvature ≥ 10 mm, plausible size.
    pub fn outline_polygon(&self) -> Result<Polygon> {
        let f = "object.outline";
        let bad = |field: &str, m: String| Err(self.err(field, m));
        let poly = match &self.object.outline {
            Outline::Circle { radius } => {
                if !(radius.is_finite() && *radius > 0.0) {
                    return bad(
                        "object.outline.circle.radius",
                        format!("must be positive, got {radius}"),
                    );
                }
                sample_arcs(
                    &[Arc {
                        c: V2::zeros(),
                        r: *radius,
                        a0: 0.0,
                        sweep: 2.0 * PI,
                    }],
                    OUTLINE_SPACING,
                )
            }
            Outline::Ellipse { semi_axes: [a, b] } => {
                if !(a.is_finite() && b.is_finite() && *a > 0.0 && *b > 0.0) {
                    return bad(
                        "object.outline.ellipse.semi_axes",
                        format!("must be positive, got [{a}, {b}]"),
                    );
                }
                let n = 4000;
                Polygon::new(
                    (0..n)
                        .map(|k| {
                            let t = 2.0 * PI * k as f64 / n as f64;
                            v2(a * t.cos(), b * t.sin())
                        })
                        .collect(),
                )
                .resampled(OUTLINE_SPACING)
            }
            Outline::Peanut {
                left_radius: r1,
                right_radius: r2,
                distance: d,
                waist_radius: rf,
            } => {
                for (n, v) in [
                    ("left_radius", r1),
                    ("right_radius", r2),
                    ("distance", d),
                    ("waist_radius", rf),
                ] {
                    if !(v.is_finite() && *v > 0.0) {
                        return bad(
                            &format!("object.outline.peanut.{n}"),
                            format!("must be positive, got {v}"),
                        );
                    }
                }
                let c1 = v2(-d / 2.0, 0.0);
                let c2 = v2(d / 2.0, 0.0);
                let (a1, a2) = (r1 + rf, r2 + rf);
                let fx = (a1 * a1 - a2 * a2) / (2.0 * d);
                let fy2 = a1 * a1 - (fx + d / 2.0).powi(2);
                if fy2 <= rf * rf || *d <= (r1 - r2).abs() {
                    return bad(f, format!("peanut lobes (radii {r1}, {r2} at distance {d}) and waist radius {rf} do not form a waist: the fillets would cross the axis or one lobe contains the other"));
                }
                let ft = v2(fx, fy2.sqrt());
                let fb = v2(fx, -fy2.sqrt());
                let ang = |p: V2, c: V2| (p.y - c.y).atan2(p.x - c.x);
                // tangent points (on the lobe, towards the fillet centre)
                let t1 = c1 + (ft - c1).normalize() * *r1;
                let t2 = c2 + (ft - c2).normalize() * *r2;
                let b1 = c1 + (fb - c1).normalize() * *r1;
                let b2 = c2 + (fb - c2).normalize() * *r2;
                sample_arcs(
                    &[
                        Arc::between(c2, *r2, ang(b2, c2), ang(t2, c2), true),
                        Arc::between(ft, *rf, ang(t2, ft), ang(t1, ft), false),
                        Arc::between(c1, *r1, ang(t1, c1), ang(b1, c1), true),
                        Arc::between(fb, *rf, ang(b1, fb), ang(b2, fb), false),
                    ],
                    OUTLINE_SPACING,
                )
            }
            Outline::Kidney {
                spine_radius: rm,
                end_radius: rc,
                half_angle: al,
            } => {
                for (n, v) in [("spine_radius", rm), ("end_radius", rc), ("half_angle", al)] {
                    if !(v.is_finite() && *v > 0.0) {
                        return bad(
                            &format!("object.outline.kidney.{n}"),
                            format!("must be positive, got {v}"),
                        );
                    }
                }
                if rc >= rm || *al >= PI / 2.0 {
                    return bad(f, format!("kidney needs end_radius < spine_radius and half_angle < π/2, got end_radius {rc}, spine_radius {rm}, half_angle {al}"));
                }
                let o = V2::zeros();
                let (aright, aleft) = (FRAC_PI_2 - al, FRAC_PI_2 + al);
                let e1 = v2(rm * aleft.cos(), rm * aleft.sin());
                let e2 = v2(rm * aright.cos(), rm * aright.sin());
                sample_arcs(
                    &[
                        Arc::between(o, rm + rc, aright, aleft, true),
                        Arc::between(e1, *rc, aleft, aleft + PI, true),
                        Arc::between(o, rm - rc, aleft, aright, false),
                        Arc::between(e2, *rc, aright + PI, aright + 2.0 * PI, true),
                    ],
                    OUTLINE_SPACING,
                )
            }
            Outline::Polygon { points } => {
                if points.len() < 4 {
                    return bad("object.outline.polygon.points", format!("a closed outline needs at least 3 distinct points plus the closing point, got {} points", points.len()));
                }
                for (i, p) in points.iter().enumerate() {
                    if !(p[0].is_finite() && p[1].is_finite()) {
                        return bad(
                            &format!("object.outline.polygon.points[{i}]"),
                            format!("must be finite, got {p:?}"),
                        );
                    }
                }
                let (first, last) = (points[0], points[points.len() - 1]);
                if (first[0] - last[0]).hypot(first[1] - last[1]) > 1e-9 {
                    return bad("object.outline.polygon.points", format!("outline is open: the last point {last:?} must repeat the first {first:?}"));
                }
                let raw = Polygon::new(
                    points[..points.len() - 1]
                        .iter()
                        .map(|p| v2(p[0], p[1]))
                        .collect(),
                );
                if let Some((i, j)) = raw.self_intersection() {
                    return bad(
                        "object.outline.polygon.points",
                        format!("outline crosses itself (edges {i} and {j})"),
                    );
                }
                raw.resampled(OUTLINE_SPACING)
            }
        };
        if let Some((i, j)) = poly.self_intersection() {
            return bad(f, format!("outline crosses itself (edges {i} and {j})"));
        }
        let (rmin, at) = poly.min_curvature_radius(OUTLINE_SPACING, 2);
        if rmin < MIN_CURVATURE_RADIUS * 0.97 {
            return bad(f, format!("radius of curvature {:.1} mm at ({:.4}, {:.4}) is below the 10 mm minimum (the proximity sensor cannot read sharper corners)", rmin * 1e3, at.x, at.y));
        }
        let (lo, hi) = poly.bounds();
        let size = (hi - lo).max();
        if !(0.02..=0.25).contains(&size) {
            return bad(
                f,
                format!(
                    "object size {:.1} mm is outside the table's 20–250 mm range",
                    size * 1e3
                ),
            );
        }
        Ok(poly)
    }
}
