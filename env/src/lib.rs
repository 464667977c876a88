//! # pmet-env
//!
//! The Probabilistic Manipulation Experiment Table (PMET) of "Pushing Using Learned
//! Manipulation Maps": one 2-DOF finger pushing one rigid object on a table whose support
//! friction is unknown and uneven, on rapier2d.
//!
//! From the bottom up (each layer uses only the ones above it in this list; docs/design.md
//! has the same table):
//! - base: [`rng`], [`error`], [`geometry`], [`profile`], [`perception`] (the shape and pose
//!   fits on a proximity cloud: pure geometry), and [`scenario`]'s config structs and outline
//!   geometry;
//! - [`robot`]: the 2-link arm, encoders and servo, and the proximity sensor;
//! - [`physics`]: the object model and its support cells, the support-friction model (stick
//!   test + regularised Coulomb), the one finger contact, the rapier world with the arm stepped
//!   per tick;
//! - [`validation`]: [`Scenario::validate`], the loaders that call it, and [`ValidScenario`]
//!   (what [`Sim`] takes: checked once, its support cells built once), above [`physics`],
//!   whose support cells reject a region that covers none;
//! - [`sim`]: [`Sim`], the table with the paper's push primitive, and the acquisition and
//!   localization procedures that drive the sensor around the object;
//! - [`suite`]: the generated tables of the suite's splits (a table's validity includes its
//!   acquisition, so it sits above [`sim`]);
//! - [`task`]: the episodic task behind `PMETPush-v0` in rooms (settings, reset, step, info,
//!   the goal view), the object frame C that learners see, and many tasks in parallel;
//! - [`render`]: pictures of a task's state (reads state only).
//!
//! Units are SI throughout; see `docs/design.md` for the frames.

pub mod error;
pub mod geometry;
pub mod perception;
pub mod physics;
pub mod profile;
pub mod render;
pub mod rng;
pub mod robot;
pub mod scenario;
pub mod sim;
pub mod suite;
pub mod task;
pub mod validation;

pub use error::{PmetError, Result};
pub use geometry::{Pose, V2};
pub use scenario::Scenario;
pub use sim::{PushRequest, PushResult, PushStatus, Sim};
pub use validation::ValidScenario;
