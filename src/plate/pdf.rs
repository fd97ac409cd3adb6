//! (in progress)
use super::page::{Page, PlateError};
pub fn to_pdf(_page: &Page) -> Result<Vec<u8>, PlateError> {
    Err(PlateError::Page("not yet".into()))
}
pub fn to_pdf_pages(_pages: &[Page]) -> Result<Vec<u8>, PlateError> {
    Err(PlateError::Page("not yet".into()))
}
