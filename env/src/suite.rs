//! The table suite: generated objects and support-friction tables in fixed, versioned splits.
//!
//! A table is [`generate`]`(split, index)`: a full, valid [`Scenario`] drawn from the stream of
//! `(split, index)` alone, so the same split and index give the same scenario bytes in any
//! process. Each split has its own index space (its own stream key), so no table of one split
//! is a table of another.
//!
//! - **Families** ([`Family`]): the parametric outlines (peanut, kidney, ellipse) and smooth
//!   random outlines (a radial Fourier series made into a `polygon` outline), at a scale of
//!   0.75–1.3×; `test-novel` holds the crescent, a kidney bent further than any `train` draw.
//! - **Support**: the whole footprint or 2–3 feet inside the outline, an optional sticky patch,
//!   base mu 0.2–0.6, both pressure models, the imperfection fields.
//! - **Bounds**: the moment-arm spread ([`Measures::moment_spread`]) keeps out objects too
//!   round for normal pushes to turn; the concavity ([`Measures::concavity`]) keeps `train`'s
//!   families below [`CONCAVITY_TRAIN_MAX`] and the novel family above
//!   [`CONCAVITY_NOVEL_MIN`].
//! - **Validity**: a draw that fails validation, acquisition or a bound is redrawn from the
//!   table's own stream, at most [`MAX_DRAWS`] times; [`Table::redraws`] counts why.
//!
//! - **Versions** ([`Version`]): any change to the generator's output is a new version, and
//!   every version stays reproducible byte for byte. Version 1 (`suite:SPLIT`, or
//!   `suite@1:SPLIT`) keeps near-round objects out; version 2 (`suite@2:SPLIT`) lets them back
//!   in, down to the moment-arm spread that pushes off the normal can turn
//!   ([`Version::min_moment_spread`]). Each version has its own streams, so no table of one is
//!   a table of the other.

use crate::error::{PmetError, Result};
use crate::geometry::{cross, v2, Polygon, V2};
use crate::rng::{Purpose, Stream};
use crate::scenario::{
    MuField, ObjectConfig, Outline, PressureModel, RegionShape, Scenario, SupportConfig,
    SupportRegion,
};
use crate::sim::Sim;
use crate::validation::ValidScenario;
use serde::Serialize;
use std::f64::consts::PI;

/// The newest version of the generator's output ([`Version::LATEST`]). Results carry the
/// version of their tables; figures from different versions are not compared.
pub const SUITE_VERSION: u32 = 2;
/// Most draws for one table before [`generate`] gives up (an error, never seen on the first
/// 200 tables of any split).
pub const MAX_DRAWS: u32 = 64;
/// Smallest moment-arm spread ([`Measures::moment_spread`]) of a version 1 table,
/// dimensionless: rounder objects are redrawn, since pushes along the normal pass too close to
/// the centroid to turn them (as on the disc).
pub const MIN_MOMENT_SPREAD: f64 = 0.12;
/// Smallest moment-arm spread of a version 2 table, dimensionless. Near-round objects come
/// back down to the spread where the map with pushes off the normal (`PMETPushAngles-v0`)
/// still reached 1 mm in ≥ 95 % of iterations on near-round ellipses: 97 % at a spread of
/// 0.065 (b/a = 0.85), 83 % at 0.042 (docs/angles.md).
pub const MIN_MOMENT_SPREAD_V2: f64 = 0.065;
/// `train`, `validation` and `test` tables have a concavity below this (dimensionless).
pub const CONCAVITY_TRAIN_MAX: f64 = 0.30;
/// `test-novel` tables have a concavity of at least this (dimensionless).
pub const CONCAVITY_NOVEL_MIN: f64 = 0.34;
/// Largest table index: indices are `0..=MAX_INDEX`.
pub const MAX_INDEX: u32 = u32::MAX >> 1;

/// A split of the suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Training tables.
    Train,
    /// Tables for choosing settings.
    Validation,
    /// Held-out tables of the training families.
    Test,
    /// Held-out tables of a family `train` never contains (the crescent).
    TestNovel,
}

impl Split {
    /// Every split, in order.
    pub const ALL: [Split; 4] = [
        Split::Train,
        Split::Validation,
        Split::Test,
        Split::TestNovel,
    ];

    /// The split's name: `train`, `validation`, `test` or `test-novel`.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::Test => "test",
            Split::TestNovel => "test-novel",
        }
    }

    /// The split of `name`, or an error listing the names.
    pub fn parse(name: &str) -> Result<Split> {
        Split::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| {
                PmetError::arg(
                    "split",
                    name,
                    "must be one of train, validation, test, test-novel",
                )
            })
    }

    /// The families drawn in this split, with their weights.
    fn families(self) -> &'static [(Family, f64)] {
        match self {
            Split::TestNovel => &[(Family::Crescent, 1.0)],
            _ => &[
                (Family::Peanut, 0.3),
                (Family::Kidney, 0.25),
                (Family::Ellipse, 0.15),
                (Family::Fourier, 0.3),
            ],
        }
    }
}

/// A version of the generator. Each is reproducible byte for byte: a version's tables never
/// change once it is published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Version {
    /// The first suite: moment-arm spread at least [`MIN_MOMENT_SPREAD`] (0.12).
    V1,
    /// Near-round objects back in: spread at least [`MIN_MOMENT_SPREAD_V2`] (0.065), and the
    /// ellipse and Fourier families drawn closer to round ([`Family`]).
    V2,
}

impl Version {
    /// Every version, oldest first.
    pub const ALL: [Version; 2] = [Version::V1, Version::V2];
    /// The newest version.
    pub const LATEST: Version = Version::V2;

    /// The version's number (1, 2).
    pub fn number(self) -> u32 {
        match self {
            Version::V1 => 1,
            Version::V2 => 2,
        }
    }

    /// The version numbered `n`, or an error naming the numbers.
    pub fn from_number(n: u32) -> Result<Version> {
        Version::ALL
            .into_iter()
            .find(|v| v.number() == n)
            .ok_or_else(|| PmetError::arg("suite_version", n, "must be 1 or 2"))
    }

    /// Smallest moment-arm spread of the version's tables (dimensionless).
    pub fn min_moment_spread(self) -> f64 {
        match self {
            Version::V1 => MIN_MOMENT_SPREAD,
            Version::V2 => MIN_MOMENT_SPREAD_V2,
        }
    }

    /// What the version adds to a table's stream key: nothing for version 1 (whose keys are
    /// those it was published with), bit 48 and up for later ones (above every split and
    /// index bit), so each version draws from streams of its own.
    fn key_bits(self) -> u64 {
        u64::from(self.number() - 1) << 48
    }

    /// The prefix of the version's names: `suite:` for version 1 (as it was published),
    /// `suite@N:` for later ones.
    fn prefix(self) -> String {
        match self {
            Version::V1 => "suite:".to_string(),
            v => format!("suite@{}:", v.number()),
        }
    }
}

/// A split of one version of the suite: what a name `suite[@N]:SPLIT` means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub struct SuiteSplit {
    /// The generator's version.
    pub version: Version,
    /// The split.
    pub split: Split,
}

impl SuiteSplit {
    /// `split` of version 1 (`suite:SPLIT`).
    pub fn v1(split: Split) -> SuiteSplit {
        SuiteSplit {
            version: Version::V1,
            split,
        }
    }

    /// The name of the whole split: `suite:SPLIT` (version 1) or `suite@N:SPLIT`.
    pub fn name(self) -> String {
        format!("{}{}", self.version.prefix(), self.split.name())
    }
}

/// A family of generated objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Two lobes and a concave waist: lobe radii 18–26 mm (the second 1–1.35× the first),
    /// centres (0.95–1.15)× the radii's sum apart, waist fillet 12–30 mm.
    Peanut,
    /// A bent band: spine radius 38–52 mm, half width 0.35–0.55× it, half angle 0.6–1.0 rad.
    Kidney,
    /// Semi-axes a = 40–60 mm and b = (0.5–0.8)·a (version 2: up to 0.88·a).
    Ellipse,
    /// r(φ) = 45 mm · (1 + a₂ cos(2φ + φ₂) + a₃ cos(3φ + φ₃) + a₄ cos(4φ + φ₄)), a₂ = 0.18–0.32,
    /// a₃ = 0–0.06, a₄ = 0–0.05 (version 2: a₂ = 0.08–0.32): smooth, elongated, sometimes with
    /// concave stretches.
    Fourier,
    /// A kidney bent further (`test-novel` only): spine radius 40–52 mm, half width 0.35–0.5×
    /// it, half angle 1.15–1.45 rad.
    Crescent,
}

impl Family {
    /// The family's name.
    pub fn name(self) -> &'static str {
        match self {
            Family::Peanut => "peanut",
            Family::Kidney => "kidney",
            Family::Ellipse => "ellipse",
            Family::Fourier => "fourier",
            Family::Crescent => "crescent",
        }
    }
}

/// Shape measures of an outline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measures {
    /// Depth of the deepest concavity (the largest distance of an outline point inside the
    /// convex hull from the hull's boundary) over √area. 0 for a convex outline.
    pub concavity: f64,
    /// RMS over the outline (equal arc lengths) of the moment arm of the inward normal push
    /// line about the centroid, over √area. 0 for a disc: no normal push turns it.
    pub moment_spread: f64,
    /// Area, m².
    pub area: f64,
    /// Largest extent of the outline, m.
    pub size: f64,
}

/// Why draws were redrawn, counted per table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Redraws {
    /// The scenario failed validation (a peanut without a waist, a foot off balance, ...).
    pub invalid: u32,
    /// The moment-arm spread was below the version's bound ([`Version::min_moment_spread`]).
    pub round: u32,
    /// The concavity lay outside the split's range.
    pub out_of_family: u32,
    /// Shape acquisition failed on the table at its mean start pose.
    pub acquisition: u32,
}

impl Redraws {
    /// All redraws.
    pub fn total(&self) -> u32 {
        self.invalid + self.round + self.out_of_family + self.acquisition
    }
}

/// A generated table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// Its split.
    pub split: Split,
    /// The generator's version (not in the table's serialized form, which is version 1's as
    /// it was published; the table's name and its scenario's name say the version).
    #[serde(skip)]
    pub version: Version,
    /// Its index in the split (None for a private table, [`generate_private`]).
    pub index: Option<u32>,
    /// Its object family.
    pub family: Family,
    /// The scenario: valid, and its shape acquires at the mean start pose.
    pub scenario: ValidScenario,
    /// The outline's measures.
    pub measures: Measures,
    /// The draws redrawn before this one.
    pub redraws: Redraws,
}

/// The name that loads a table: `suite:SPLIT/INDEX` (version 1) or `suite@N:SPLIT/INDEX`.
pub fn table_name(split: SuiteSplit, index: u32) -> String {
    format!("{}/{}", split.name(), index)
}

/// `suite[@N]:SPLIT/INDEX` as (split, index); `suite[@N]:SPLIT` as (split, None); anything
/// else None. `suite:` is version 1, the suite as it was first published.
pub fn parse_name(name: &str) -> Option<Result<(SuiteSplit, Option<u32>)>> {
    let (version, rest) = if let Some(rest) = name.strip_prefix("suite:") {
        (Ok(Version::V1), rest)
    } else {
        let (v, rest) = name.strip_prefix("suite@")?.split_once(':')?;
        let version = v
            .parse::<u32>()
            .ok()
            .and_then(|n| Version::from_number(n).ok())
            .ok_or_else(|| {
                PmetError::arg(
                    "scenario",
                    name,
                    "the suite version (suite@N:SPLIT) must be 1 or 2",
                )
            });
        (version, rest)
    };
    let (split, index) = match rest.split_once('/') {
        Some((s, i)) => (s, Some(i)),
        None => (rest, None),
    };
    Some(version.and_then(|version| {
        let split = SuiteSplit {
            version,
            split: Split::parse(split)?,
        };
        match index {
            None => Ok((split, None)),
            Some(i) => match i.parse::<u32>() {
                Ok(i) if i <= MAX_INDEX => Ok((split, Some(i))),
                _ => Err(PmetError::arg(
                    "scenario",
                    name,
                    format!("the table index must be an integer in 0..={MAX_INDEX}"),
                )),
            },
        }
    }))
}

/// Where a task's tables come from: one scenario, or a split of the suite (a table drawn at
/// every trial).
#[derive(Debug, Clone, PartialEq)]
pub enum TableSource {
    /// One scenario for every trial, validated.
    Scenario(ValidScenario),
    /// A table of the split at every trial, by an index from the task stream.
    Split(SuiteSplit),
}

impl From<ValidScenario> for TableSource {
    fn from(sc: ValidScenario) -> Self {
        TableSource::Scenario(sc)
    }
}

impl TableSource {
    /// `suite[@N]:SPLIT` (a split), `suite[@N]:SPLIT/INDEX` (that table), a shipped scenario's name or
    /// a scenario file's path: the one loader of every scenario name (each validated once).
    pub fn load(name: &str) -> Result<TableSource> {
        match parse_name(name) {
            Some(Ok((split, None))) => Ok(TableSource::Split(split)),
            Some(Ok((split, Some(i)))) => Ok(generate(split, i)?.scenario.into()),
            Some(Err(e)) => Err(e),
            None => Ok(ValidScenario::load(name)?.into()),
        }
    }
}

/// A scenario by name: `suite:SPLIT/INDEX` (a generated table), a shipped name or a path. A
/// split without an index is an error here: it is many tables, which only a task draws from.
pub fn load_scenario(name: &str) -> Result<ValidScenario> {
    match TableSource::load(name)? {
        TableSource::Scenario(sc) => Ok(sc),
        TableSource::Split(_) => Err(PmetError::arg(
            "scenario",
            name,
            "a split is many tables: name one as suite:SPLIT/INDEX, or give the split to an env, \
             which draws a table at every trial",
        )),
    }
}

/// The table `index` of `split`.
pub fn generate(split: SuiteSplit, index: u32) -> Result<Table> {
    if index > MAX_INDEX {
        return Err(PmetError::arg(
            "index",
            index,
            format!("must be at most {MAX_INDEX}"),
        ));
    }
    let key = split.version.key_bits() | ((split.split as u64 + 1) << 32) | index as u64;
    draw_table(
        split,
        Some(index),
        Stream::new(key, Purpose::Suite),
        format!(
            "suite-v{}-{}-{index}",
            split.version.number(),
            split.split.name()
        ),
        table_name(split, index),
    )
}

/// A private table of `split` (the sealed evaluation's, `pmet eval --secret`): drawn exactly
/// as the split's own tables are, so from the same distribution, but from a 64-bit `key` (an
/// HMAC of the evaluator's key) on the stream [`Purpose::PrivateSuite`], which no public index
/// reaches. It has no index, so there is no public table to look it up by, and its 2⁶⁴ keys
/// cannot be enumerated. Every version has private tables of its own.
pub fn generate_private(split: SuiteSplit, key: u64) -> Result<Table> {
    // each split its own stream of a key, as each has its own index space; later versions
    // turn the key again (version 1's streams are the ones it was published with)
    let seed = key ^ (split.split as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let seed = match split.version {
        Version::V1 => seed,
        v => seed ^ u64::from(v.number()).wrapping_mul(0xd1b5_4a32_d192_ed03),
    };
    draw_table(
        split,
        None,
        Stream::new(seed, Purpose::PrivateSuite),
        format!(
            "suite-v{}-{}-private",
            split.version.number(),
            split.split.name()
        ),
        format!("a private table of {}", split.name()),
    )
}

/// Draw a table of `split` from `rng` (a table's own stream): `name` is its scenario's name,
/// `label` what its description calls it. Redraws until a draw is valid, within the bounds
/// and acquires, at most [`MAX_DRAWS`] times.
fn draw_table(
    split: SuiteSplit,
    index: Option<u32>,
    mut rng: Stream,
    name: String,
    label: String,
) -> Result<Table> {
    let mut redraws = Redraws::default();
    for _ in 0..MAX_DRAWS {
        let family = pick(&mut rng, split.split.families());
        let outline = draw_outline(&mut rng, family, split.version);
        let mut sc = Scenario {
            name: name.clone(),
            description: String::new(),
            object: ObjectConfig {
                outline,
                mass: 1.0,
                support: SupportConfig {
                    regions: vec![],
                    cell_pitch: 0.004,
                    pressure: PressureModel::Balanced,
                    imperfection: MuField::default(),
                    per_push: MuField::default(),
                },
                finger_friction: 0.2,
            },
            finger: Default::default(),
            push: Default::default(),
            sensors: Default::default(),
            perception: Default::default(),
            physics: Default::default(),
            table: Default::default(),
            task: Default::default(),
        };
        let Ok(poly) = sc.outline_polygon() else {
            redraws.invalid += 1;
            continue;
        };
        let measures = measure(&poly);
        if measures.moment_spread < split.version.min_moment_spread() {
            redraws.round += 1;
            continue;
        }
        let novel = split.split == Split::TestNovel;
        if (novel && measures.concavity < CONCAVITY_NOVEL_MIN)
            || (!novel && measures.concavity >= CONCAVITY_TRAIN_MAX)
        {
            redraws.out_of_family += 1;
            continue;
        }
        let support = draw_support(&mut rng, &poly, measures.area);
        sc.object.mass = round(measures.area * rng.range(30.0, 55.0), 1e-4);
        sc.object.support = support.config;
        sc.description = format!(
            "Generated table {} (suite v{}): a {} object of {:.0} mm and {:.0} g on {}.",
            label,
            split.version.number(),
            family.name(),
            measures.size * 1e3,
            sc.object.mass * 1e3,
            support.summary
        );
        let Ok(valid) = ValidScenario::new(sc.clone()) else {
            redraws.invalid += 1;
            continue;
        };
        let acquisition_seed = (rng.uniform() * (u64::MAX as f64)) as u64;
        if !acquires(&valid, acquisition_seed) {
            redraws.acquisition += 1;
            continue;
        }
        return Ok(Table {
            split: split.split,
            version: split.version,
            index,
            family,
            scenario: valid,
            measures,
            redraws,
        });
    }
    Err(PmetError::Internal(format!(
        "{label} found no valid table in {MAX_DRAWS} draws ({redraws:?})"
    )))
}

/// Does the shape of `sc` acquire at the mean start pose, with the sim seeded by `seed`?
fn acquires(sc: &ValidScenario, seed: u64) -> bool {
    let Ok(mut sim) = Sim::from_valid(sc.clone(), seed) else {
        return false;
    };
    let p = sc.task.start_pose;
    sim.set_object_pose(crate::geometry::Pose::new(p[0], p[1], p[2]))
        .is_ok()
        && sim.acquire().is_ok()
}

/// One of `items` by weight.
fn pick<T: Copy>(rng: &mut Stream, items: &[(T, f64)]) -> T {
    let total: f64 = items.iter().map(|(_, w)| w).sum();
    let mut u = rng.uniform() * total;
    for (t, w) in items {
        if u < *w {
            return *t;
        }
        u -= w;
    }
    items[items.len() - 1].0
}

/// A uniform index below `n`.
fn below(rng: &mut Stream, n: usize) -> usize {
    ((rng.uniform() * n as f64) as usize).min(n - 1)
}

/// `x` rounded to a multiple of `q` (so that a printed table is short and reads back the same).
fn round(x: f64, q: f64) -> f64 {
    (x / q).round() * q
}

/// Length rounded to the micrometre, m.
fn um(x: f64) -> f64 {
    round(x, 1e-6)
}

/// An outline of `family`, with its scale drawn (0.75–1.3×).
fn draw_outline(rng: &mut Stream, family: Family, version: Version) -> Outline {
    // version 2 widens the two families that can be near-round towards round: ellipses up to
    // b/a = 0.88, Fourier outlines from a₂ = 0.08 (the spread bound redraws the roundest)
    let (ellipse_hi, fourier_lo) = match version {
        Version::V1 => (0.8, 0.18),
        Version::V2 => (0.88, 0.08),
    };
    let s = rng.range(0.75, 1.3);
    match family {
        Family::Peanut => {
            let r1 = rng.range(0.018, 0.026);
            let r2 = r1 * rng.range(1.0, 1.35);
            let d = (r1 + r2) * rng.range(0.95, 1.15);
            let rf = rng.range(0.012, 0.030);
            let (r1, r2) = if rng.uniform() < 0.5 {
                (r1, r2)
            } else {
                (r2, r1)
            };
            Outline::Peanut {
                left_radius: um(r1 * s),
                right_radius: um(r2 * s),
                distance: um(d * s),
                waist_radius: um(rf * s),
            }
        }
        Family::Kidney | Family::Crescent => {
            let (rm_lo, width_hi, al) = match family {
                Family::Kidney => (0.038, 0.55, rng.range(0.6, 1.0)),
                _ => (0.040, 0.5, rng.range(1.15, 1.45)),
            };
            let rm = rng.range(rm_lo, 0.052);
            let rc = rm * rng.range(0.35, width_hi);
            Outline::Kidney {
                spine_radius: um(rm * s),
                end_radius: um(rc * s),
                half_angle: round(al, 1e-4),
            }
        }
        Family::Ellipse => {
            let a = rng.range(0.040, 0.060);
            let b = a * rng.range(0.5, ellipse_hi);
            Outline::Ellipse {
                semi_axes: [um(a * s), um(b * s)],
            }
        }
        Family::Fourier => {
            let r0 = 0.045 * s;
            let amp = [
                rng.range(fourier_lo, 0.32),
                rng.range(0.0, 0.06),
                rng.range(0.0, 0.05),
            ];
            let phase = [
                rng.range(0.0, 2.0 * PI),
                rng.range(0.0, 2.0 * PI),
                rng.range(0.0, 2.0 * PI),
            ];
            let n = 360;
            let mut points: Vec<[f64; 2]> = (0..n)
                .map(|k| {
                    let f = 2.0 * PI * k as f64 / n as f64;
                    let r = r0
                        * (1.0
                            + (0..3)
                                .map(|h| amp[h] * ((h as f64 + 2.0) * f + phase[h]).cos())
                                .sum::<f64>());
                    [um(r * f.cos()), um(r * f.sin())]
                })
                .collect();
            points.push(points[0]);
            Outline::Polygon { points }
        }
    }
}

/// A drawn support and its one-line summary.
struct Support {
    config: SupportConfig,
    summary: String,
}

/// The support under the outline `poly` (outline frame) of `area`: the footprint or 2–3
/// feet, maybe a sticky patch, the pressure model and the mu fields.
fn draw_support(rng: &mut Stream, poly: &Polygon, area: f64) -> Support {
    let mu = round(rng.range(0.2, 0.6), 1e-3);
    let com = poly.moments().centroid;
    let kind = rng.uniform();
    let mut regions = vec![];
    let mut summary;
    if kind < 0.4 {
        regions.push(SupportRegion {
            shape: RegionShape::Footprint,
            mu,
            label: "whole footprint".into(),
        });
        summary = format!("its whole footprint (mu {mu})");
    } else {
        let feet = if kind < 0.75 { 2 } else { 3 };
        let (axis, half) = principal_axis(poly, com);
        let phase = rng.range(0.0, 2.0 * PI);
        for k in 0..feet {
            let (dir, reach) = if feet == 2 {
                let sign = if k == 0 { 1.0 } else { -1.0 };
                (axis * sign, half * rng.range(0.35, 0.6))
            } else {
                let a = phase + 2.0 * PI * k as f64 / 3.0 + rng.range(-0.3, 0.3);
                (v2(a.cos(), a.sin()), area.sqrt() * rng.range(0.15, 0.3))
            };
            let c = com + dir * reach;
            let r = (area.sqrt() * rng.range(0.12, 0.2)).max(0.008);
            regions.push(SupportRegion {
                shape: RegionShape::Circle {
                    center: [um(c.x), um(c.y)],
                    radius: um(r),
                },
                mu: round(mu * rng.range(0.85, 1.15), 1e-3),
                label: format!("foot {}", k + 1),
            });
        }
        summary = format!("{feet} feet (mu about {mu})");
    }
    if rng.uniform() < 0.3 {
        let sticky = round(rng.range((mu + 0.15).min(0.85), 0.9), 1e-3);
        // on one of the feet, or somewhere on the footprint
        let on = &regions[below(rng, regions.len())].shape;
        let (c, r) = match on {
            RegionShape::Circle { center, radius } => {
                (v2(center[0], center[1]), radius * rng.range(0.5, 1.0))
            }
            _ => {
                let p = poly.pts[below(rng, poly.len())];
                let r = area.sqrt() * rng.range(0.1, 0.2);
                (com + (p - com) * rng.range(0.3, 0.7), r)
            }
        };
        regions.push(SupportRegion {
            shape: RegionShape::Circle {
                center: [um(c.x), um(c.y)],
                radius: um(r),
            },
            mu: sticky,
            label: "sticky patch".into(),
        });
        summary.push_str(&format!(" with a sticky patch (mu {sticky})"));
    }
    let pressure = if rng.uniform() < 0.7 {
        PressureModel::Balanced
    } else {
        PressureModel::Uniform
    };
    let imperfection = MuField {
        amplitude: round(rng.range(0.0, 0.25), 1e-3),
        wavelength: round(rng.range(0.015, 0.035), 1e-4),
        modes: 8,
    };
    let per_push = MuField {
        amplitude: round(rng.range(0.02, 0.08), 1e-3),
        wavelength: round(rng.range(0.02, 0.04), 1e-4),
        modes: 6,
    };
    Support {
        config: SupportConfig {
            regions,
            cell_pitch: 0.004,
            pressure,
            imperfection,
            per_push,
        },
        summary,
    }
}

/// The unit principal axis of the area of `poly` about `com` (its long axis), and the half
/// extent of the outline along it, m.
fn principal_axis(poly: &Polygon, com: V2) -> (V2, f64) {
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    // second moments of the lamina from the edges (Green's theorem)
    for i in 0..poly.len() {
        let (p, q) = poly.edge(i);
        let (p, q) = (p - com, q - com);
        let c = cross(p, q);
        sxx += c * (p.y * p.y + p.y * q.y + q.y * q.y);
        syy += c * (p.x * p.x + p.x * q.x + q.x * q.x);
        sxy += c * (p.x * q.y + 2.0 * p.x * p.y + 2.0 * q.x * q.y + q.x * p.y);
    }
    // sxx ∝ ∫y², syy ∝ ∫x², sxy ∝ ∫xy (common positive factors dropped)
    let (ixx, iyy, ixy) = (syy / 12.0, sxx / 12.0, sxy / 24.0);
    let angle = 0.5 * (2.0 * ixy).atan2(ixx - iyy);
    let axis = v2(angle.cos(), angle.sin());
    let half = poly
        .pts
        .iter()
        .map(|p| (p - com).dot(&axis).abs())
        .fold(0.0, f64::max);
    (axis, half)
}

/// The measures of the dense outline `poly` (1 mm spacing, counter-clockwise).
pub fn measure(poly: &Polygon) -> Measures {
    let m = poly.moments();
    let scale = m.area.sqrt();
    let hull = convex_hull(&poly.pts);
    let concavity = poly
        .pts
        .iter()
        .map(|p| {
            (0..hull.len())
                .map(|i| segment_distance(*p, hull[i], hull[(i + 1) % hull.len()]))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
        / scale;
    let n = poly.len();
    let sum_sq: f64 = (0..n)
        .map(|i| {
            let (a, b) = (poly.pts[(i + n - 1) % n], poly.pts[(i + 1) % n]);
            let t = (b - a).normalize();
            // the push line through p along the inward normal (t rotated left); its moment arm
            // about the centroid is |(p − c) × n| = |(p − c) · t|
            let p = poly.pts[i] - m.centroid;
            p.dot(&t).powi(2)
        })
        .sum();
    let (lo, hi) = poly.bounds();
    Measures {
        concavity,
        moment_spread: (sum_sq / n as f64).sqrt() / scale,
        area: m.area,
        size: (hi - lo).max(),
    }
}

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(p: V2, a: V2, b: V2) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
    (a + ab * t - p).norm()
}

/// The convex hull of `pts`, counter-clockwise (Andrew's monotone chain).
fn convex_hull(pts: &[V2]) -> Vec<V2> {
    let mut p: Vec<V2> = pts.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let mut hull: Vec<V2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &V2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(
                    hull[hull.len() - 1] - hull[hull.len() - 2],
                    q - hull[hull.len() - 2],
                ) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hull of a square with an inner point is the square; a convex outline has no
    /// concavity, and a disc's moment-arm spread is zero.
    #[test]
    fn measures_of_known_shapes() {
        let sq = [
            v2(0.0, 0.0),
            v2(1.0, 0.0),
            v2(0.5, 0.5),
            v2(1.0, 1.0),
            v2(0.0, 1.0),
        ];
        assert_eq!(convex_hull(&sq).len(), 4);
        let n = 2000;
        let disc = Polygon::new(
            (0..n)
                .map(|k| {
                    let a = 2.0 * PI * k as f64 / n as f64;
                    v2(0.05 * a.cos(), 0.05 * a.sin())
                })
                .collect(),
        );
        let m = measure(&disc);
        assert!(m.concavity < 1e-9, "{m:?}");
        assert!(m.moment_spread < 1e-6, "{m:?}");
        assert!((m.area - PI * 0.0025).abs() < 1e-5);
    }

    /// A notch of known depth: a 100 mm square with a 20 mm deep rectangular bite out of one
    /// side has concavity 0.02/√area.
    #[test]
    fn concavity_of_a_notch() {
        let pts = vec![
            v2(0.0, 0.0),
            v2(0.04, 0.0),
            v2(0.04, 0.02),
            v2(0.06, 0.02),
            v2(0.06, 0.0),
            v2(0.1, 0.0),
            v2(0.1, 0.1),
            v2(0.0, 0.1),
        ];
        let poly = Polygon::new(pts);
        let m = measure(&poly);
        let want = 0.02 / (0.01f64 - 0.0004).sqrt();
        assert!(
            (m.concavity - want).abs() < 1e-9,
            "{} vs {want}",
            m.concavity
        );
    }

    /// The same split and index give the same table; tables of different splits or indices
    /// differ; every table validates again from its JSON text.
    #[test]
    fn tables_are_pure_functions_of_split_and_index() {
        for split in Split::ALL {
            for i in 0..2 {
                let a = generate(SuiteSplit::v1(split), i).unwrap();
                let b = generate(SuiteSplit::v1(split), i).unwrap();
                assert_eq!(a.scenario.to_json(), b.scenario.to_json());
                let back = Scenario::from_json(&a.scenario.to_json(), "back").unwrap();
                assert_eq!(back, *a.scenario);
                let other = generate(SuiteSplit::v1(split), i + 1).unwrap();
                assert_ne!(a.scenario.object, other.scenario.object);
            }
        }
        assert_ne!(
            generate(SuiteSplit::v1(Split::Train), 0)
                .unwrap()
                .scenario
                .object,
            generate(SuiteSplit::v1(Split::Test), 0)
                .unwrap()
                .scenario
                .object
        );
    }

    /// A private table is a pure function of its split and key, validates, keeps the split's
    /// families and bounds, and is none of the split's first public tables (its stream is one
    /// of its own).
    #[test]
    fn private_tables_are_pure_functions_of_their_key_and_not_public() {
        let public: Vec<_> = (0..20)
            .map(|i| {
                generate(SuiteSplit::v1(Split::Test), i)
                    .unwrap()
                    .scenario
                    .object
                    .clone()
            })
            .collect();
        for key in [0u64, 1, 0x9e37_79b9_7f4a_7c15, u64::MAX] {
            let a = generate_private(SuiteSplit::v1(Split::Test), key).unwrap();
            let b = generate_private(SuiteSplit::v1(Split::Test), key).unwrap();
            assert_eq!(a.scenario.to_json(), b.scenario.to_json());
            assert!(a.index.is_none() && a.scenario.name.ends_with("-private"));
            assert!(a.scenario.validate().is_ok());
            assert!(a.measures.moment_spread >= MIN_MOMENT_SPREAD);
            assert!(a.measures.concavity < CONCAVITY_TRAIN_MAX);
            assert!(!public.contains(&a.scenario.object), "key {key}");
            // the public table whose stream key is this private key differs too
            let k = (key & u64::from(MAX_INDEX)) as u32;
            assert_ne!(
                generate(SuiteSplit::v1(Split::Test), k)
                    .unwrap()
                    .scenario
                    .object,
                a.scenario.object
            );
        }
        let novel = generate_private(SuiteSplit::v1(Split::TestNovel), 5).unwrap();
        assert_eq!(novel.family, Family::Crescent);
        assert_ne!(
            generate_private(SuiteSplit::v1(Split::Train), 5)
                .unwrap()
                .scenario
                .object,
            generate_private(SuiteSplit::v1(Split::Test), 5)
                .unwrap()
                .scenario
                .object
        );
    }

    #[test]
    fn names_parse() {
        let v1 = SuiteSplit::v1;
        assert_eq!(
            parse_name("suite:test-novel/7").unwrap().unwrap(),
            (v1(Split::TestNovel), Some(7))
        );
        assert_eq!(
            parse_name("suite:train").unwrap().unwrap(),
            (v1(Split::Train), None)
        );
        assert_eq!(
            parse_name("suite@1:train/3").unwrap().unwrap(),
            (v1(Split::Train), Some(3))
        );
        let v2 = SuiteSplit {
            version: Version::V2,
            split: Split::Test,
        };
        assert_eq!(parse_name("suite@2:test").unwrap().unwrap(), (v2, None));
        assert_eq!(table_name(v2, 4), "suite@2:test/4");
        assert_eq!(table_name(v1(Split::Test), 4), "suite:test/4");
        assert!(parse_name("peanut").is_none());
        assert!(parse_name("suite:nope/1").unwrap().is_err());
        assert!(parse_name("suite:test/-1").unwrap().is_err());
        let e = parse_name("suite@3:test").unwrap().unwrap_err().to_string();
        assert!(e.contains("suite@3:test") && e.contains("1 or 2"), "{e}");
        assert!(parse_name("suite@x:test").unwrap().is_err());
    }

    /// Version 2 draws from streams of its own: its tables are not version 1's, they keep
    /// every bound but the lower spread bound, and some of its first tables are rounder than
    /// version 1 allows (the near-round objects it brings back).
    #[test]
    fn version_2_brings_back_near_round_tables_and_nothing_else_changes() {
        let v2 = |split| SuiteSplit {
            version: Version::V2,
            split,
        };
        let mut round = 0;
        for i in 0..40 {
            let a = generate(v2(Split::Test), i).unwrap();
            let b = generate(SuiteSplit::v1(Split::Test), i).unwrap();
            assert_ne!(a.scenario.object, b.scenario.object, "table {i}");
            assert!(a.scenario.name.starts_with("suite-v2-test-"));
            assert!(a.measures.moment_spread >= MIN_MOMENT_SPREAD_V2);
            assert!(a.measures.concavity < CONCAVITY_TRAIN_MAX);
            assert!(b.measures.moment_spread >= MIN_MOMENT_SPREAD);
            round += usize::from(a.measures.moment_spread < MIN_MOMENT_SPREAD);
        }
        assert!(round >= 2, "{round} of 40 version 2 tables are near-round");
        let p2 = generate_private(v2(Split::Test), 9).unwrap();
        let p1 = generate_private(SuiteSplit::v1(Split::Test), 9).unwrap();
        assert_ne!(p1.scenario.object, p2.scenario.object);
        assert!(p2.scenario.name.ends_with("-private") && p2.scenario.name.starts_with("suite-v2"));
        assert_eq!(
            generate_private(v2(Split::TestNovel), 9).unwrap().family,
            Family::Crescent
        );
    }
}
