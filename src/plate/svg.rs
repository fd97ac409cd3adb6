//! (in progress)
use super::page::{Page, PlateError};
pub fn to_svg(_page: &Page) -> Result<String, PlateError> {
    Err(PlateError::Page("not yet".into()))
}
