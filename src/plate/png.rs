//! (in progress)
use super::page::{Page, PlateError};
pub struct Raster {
    pub width: u32,
    pub height: u32,
    pub grey: Vec<u8>,
}
pub fn rasterize(_page: &Page, _px_per_mm: f64) -> Result<Raster, PlateError> {
    Err(PlateError::Page("not yet".into()))
}
pub fn to_png(_page: &Page, _px_per_mm: f64) -> Result<Vec<u8>, PlateError> {
    Err(PlateError::Page("not yet".into()))
}
