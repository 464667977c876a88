//! The robot: the 2-link arm with its encoders and servo, and the proximity sensor on its
//! fingertip. The accelerometer is read in the world's tick loop ([`crate::physics::world`]).

pub mod finger;
pub mod sensing;
