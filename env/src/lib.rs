//! # pmet-env
//!
//! The Probabilistic Manipulation Experiment Table (PMET) of "Pushing Using Learned
//! Manipulation Maps": one 2-DOF finger pushing one rigid object on a table whose support
//! friction is unknown and uneven, on rapier2d.
//!
//! - [`scenario`]: scenario files (object, support friction, finger, physics, task).
//! - [`support`]: the object model and its support cells.
//! - [`friction`]: the support-friction model (stick test + regularised Coulomb).
//! - [`finger`]: the 2-link arm, encoders and servo.
//! - [`world`]: the rapier world stepped one control tick at a time.
//! - [`contact`]: the one finger contact between the fingertip ball and the outline.
//! - [`sim`]: [`Sim`], the table with the paper's push primitive.
//! - [`frame`]: the object frame C that learners see (trial-invariant actions and observations).
//!
//! Units are SI throughout; see `docs/design.md` for the frames.

pub mod batch;
pub mod contact;
pub mod error;
pub mod finger;
pub mod frame;
pub mod friction;
pub mod geometry;
pub mod perception;
pub mod profile;
pub mod render;
pub mod rng;
pub mod scenario;
pub mod sensing;
pub mod sim;
pub mod support;
pub mod task;
pub mod world;

pub use error::{PmetError, Result};
pub use geometry::{Pose, V2};
pub use scenario::Scenario;
pub use sim::{PushRequest, PushResult, PushStatus, Sim};
