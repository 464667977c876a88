//! The physics: the object's model and support cells, the support-friction model, the one
//! finger contact, and the rapier world that steps them one control tick at a time.

pub mod contact;
pub mod friction;
pub mod support;
pub mod world;
