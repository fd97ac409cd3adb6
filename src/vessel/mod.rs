//! Vessel geometry: the rotational axis and base plane (the vessel frame), plane sections and
//! profiles, and the measurements taken from them.
//!
//! Everything here is pure geometry on a [`Mesh`](crate::mesh::Mesh) in millimetres:
//! (mesh, parameters) → values, deterministic, parallel inside.

pub mod analyze;
pub mod axis;
pub mod base;
pub mod complete;
pub mod frame;
pub mod measure;
pub mod profile;
pub mod reconstruct;
pub mod section;

pub use analyze::{Analysis, AnalysisParams, analyze};
pub use base::{Orientation, orient};
pub use frame::Frame;
