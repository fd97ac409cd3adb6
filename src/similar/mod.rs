//! Similarity of finds by their profiles, and their classification into types.
//!
//! The flow (see `../shared/DESIGN.md`): a profile ([`ProfileShape`]: the outer and inner
//! wall in the vessel frame, from a scan's measurement or a drawing) is described by its
//! profile functions ([`descriptor`]), descriptors are compared by documented distances
//! ([`distance`]: nearest finds, nearest type), and the catalogue's profiles are grouped into
//! types by hierarchical clustering ([`cluster`]). Drawn profiles are read from SVG
//! ([`svg`]). Everything here is pure: no catalogue, no files besides the SVG reader.

pub mod cluster;
pub mod descriptor;
pub mod distance;
pub mod svg;

use serde::{Deserialize, Serialize};

pub use cluster::{Dendrogram, Linkage, Merge, adjusted_rand_index, condensed_matrix, linkage};
pub use descriptor::{Descriptor, DescriptorParams, Proportions, UnitKind, describe};
pub use distance::{
    Assignment, Comparison, DiffersAt, DistanceParams, Method, Scale, Space, Term, TypeScore,
    assign, compare, distance, nearest,
};

/// A profile as the similarity module sees it: vessel frame (r, z), r from the axis, z up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileShape {
    /// Outer wall from the base centre (or the lowest preserved point) up to the lip.
    pub outer: Vec<[f64; 2]>,
    /// Inner wall from the lip down to the floor (may be empty).
    pub inner: Vec<[f64; 2]>,
    /// Millimetres per unit of r and z (1 for a scan); None when the scale is unknown (a
    /// drawing without scale).
    pub mm_per_unit: Option<f64>,
    /// r is the distance from the true axis (false for a drawing without axis).
    pub axis_known: bool,
    /// The top of the outer wall is the lip (false for a body or base sherd).
    pub rim: bool,
    /// The outer wall reaches the axis at the bottom (a complete profile).
    pub base_complete: bool,
    /// The walls were split from a drawn closed section (a break face may end them).
    #[serde(default)]
    pub drawn: bool,
}

/// Errors of the similarity module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimilarError {
    /// The profile cannot be described.
    #[error("profile: {0}")]
    Profile(String),
    /// Invalid parameters.
    #[error("parameters: {0}")]
    Params(String),
    /// A stored descriptor cannot be read.
    #[error("stored descriptor: {0}")]
    Corrupt(String),
}
