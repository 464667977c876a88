//! # pmet-agents
//!
//! Agents for the PMET table. The paper's manipulation map and its greedy planner land here
//! (issue "The manipulation-map agent and the seeded evaluation harness"); agents see only what
//! a real robot sees (the estimated shape and pose), never the world. Nothing is implemented
//! yet: this crate only fixes its place in the workspace.
