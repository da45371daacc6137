//! Detection, location and branch switching at symmetry-breaking
//! bifurcation points.

use crate::atlas::{Atlas, AtlasError, AtlasOptions};
use crate::continuation::Observer;
use crate::model::Model;

pub fn build_atlas(_model: &Model, _options: &AtlasOptions, _observer: &dyn Observer) -> Result<Atlas, AtlasError> {
    Err(AtlasError::NoSeed("not implemented yet".into()))
}
