//! The backend of [`super::Recorder`] when geoloop is built without the `record` feature:
//! opening a recording fails with [`RecordError::NotBuilt`], so no stream ever exists (the
//! type has no values) and the logging calls below can never run.

use std::path::Path;

use super::RecordError;
use super::recorder::{RecordingSummary, Stamp};

/// No recording stream can exist without the `record` feature.
pub(super) enum Stream {}

impl Stream {
    pub fn create(_path: &Path, _application_id: &str) -> Result<Stream, RecordError> {
        Err(RecordError::NotBuilt)
    }

    pub fn finish(self, _path: &Path) -> Result<(), RecordError> {
        match self {}
    }

    pub fn mesh(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _positions_mm: &[[f32; 3]],
        _normals: Option<&[[f32; 3]]>,
        _triangles: &[[u32; 3]],
        _color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn transform(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _translation_mm: [f32; 3],
        _quaternion_xyzw: [f32; 4],
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn pinhole(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _focal_px: f32,
        _size_px: [u32; 2],
        _image_plane_distance_mm: f32,
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn axes(&self, _stamp: Stamp, _entity: &str, _length_mm: f32) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn image_l8(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _bytes: Vec<u8>,
        _size_px: [u32; 2],
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn points2d(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _positions_px: &[[f32; 2]],
        _radius_px: f32,
        _color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn points3d(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _positions_mm: &[[f32; 3]],
        _radius_mm: f32,
        _color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn line_strip(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _positions_mm: &[[f32; 3]],
        _radius_mm: f32,
        _color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn scalar(&self, _stamp: Stamp, _entity: &str, _value: f64) -> Result<(), RecordError> {
        match *self {}
    }

    pub fn markdown(
        &self,
        _stamp: Stamp,
        _entity: &str,
        _markdown: &str,
    ) -> Result<(), RecordError> {
        match *self {}
    }
}

/// Reading needs rerun's decoder too.
pub(super) fn read(_path: &Path) -> Result<RecordingSummary, RecordError> {
    Err(RecordError::NotBuilt)
}
