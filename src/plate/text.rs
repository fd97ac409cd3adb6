//! (in progress: replaced by the font module)
use super::page::{PlateError, SubPath, TextItem};
pub fn advance_mm(text: &str, size_mm: f64) -> f64 {
    text.chars().count() as f64 * 0.55 * size_mm
}
pub fn outline(_item: &TextItem) -> Result<Vec<SubPath>, PlateError> {
    Ok(Vec::new())
}
pub fn line_height_mm(size_mm: f64) -> f64 {
    1.164 * size_mm
}
pub fn ascent_mm(size_mm: f64) -> f64 {
    0.928 * size_mm
}
