//! Scenario files: the object (outline, mass, support friction), the finger, the physics
//! settings, the table and the task. One JSON file per scenario under `scenarios/`; the shipped
//! ones are compiled into the library so they travel with the wheel.
//!
//! All quantities are SI (metres, kilograms, seconds, radians). Unknown fields are rejected with
//! the field's dotted path; [`Scenario::validate`] checks every value against its range.
//!
//! This module and `outline` (the outline forms sampled into the dense outline polygon) hold
//! the configuration and use only the base layers (`error`, `geometry`, `rng`, `perception`'s
//! settings). Checking a scenario builds its support cells, so it lives in its own layer above
//! the physics: [`crate::validation`] ([`Scenario::validate`], the loaders, and
//! [`crate::validation::ValidScenario`], what the simulation takes).

mod outline;

pub use outline::{MIN_CURVATURE_RADIUS, OUTLINE_SPACING};

use crate::error::{PmetError, Result};
use crate::geometry::Pose;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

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
            $(($name, include_str!(concat!("../../../scenarios/", $name, ".json")))),*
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

    /// The error for a bad value of `field` (its dotted path) in this scenario, for the checks
    /// in `outline` and `validate`.
    pub(crate) fn err(&self, field: &str, message: String) -> PmetError {
        PmetError::Scenario {
            scenario: self.name.clone(),
            field: field.to_string(),
            message,
        }
    }
}
