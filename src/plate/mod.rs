//! Publication drawings and plates.
//!
//! [`page`] is the format-independent page (paths, images, text in mm); [`text`] lays text
//! out with the bundled font (DejaVu Sans, `fonts/LICENSE`); [`svg`], [`png`] and [`pdf`]
//! write a page. [`drawing`] makes the archaeological vessel drawing (section left, view
//! right, axis, rim and base lines), [`section`] plane sections of any find, and [`layout`]
//! the A4 plates with the scale bar and the measurement table.

pub mod drawing;
pub mod layout;
pub mod page;
pub mod pdf;
pub mod png;
pub mod section;
pub mod svg;
pub mod text;
