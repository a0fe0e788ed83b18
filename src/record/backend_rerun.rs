//! The rerun backend of [`super::Recorder`] (feature `record`): plain arrays in, rerun
//! archetypes out, written by rerun's file sink; and the reader behind
//! [`super::read_recording`], built on rerun's own `.rrd` decoder. The only file of the crate,
//! with its sibling reader below, that names rerun.

use std::io::BufReader;
use std::path::Path;

use rerun::archetypes::{
    Image, LineStrips3D, Mesh3D, Pinhole, Points2D, Points3D, Scalars, TextDocument, Transform3D,
    TransformAxes3D, ViewCoordinates,
};
use rerun::datatypes::Quaternion;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use rerun::{ApplicationId, AsComponents, RecordingStream, RecordingStreamBuilder};

use super::recorder::{EntitySummary, RecordingSummary, Stamp};
use super::{RecordError, TIMELINE_STEP, TIMELINE_TIME};

/// An open recording stream writing one `.rrd` file.
pub(super) struct Stream {
    rec: RecordingStream,
}

impl Stream {
    pub fn create(path: &Path, application_id: &str) -> Result<Stream, RecordError> {
        let application_id = ApplicationId::try_new(application_id).map_err(|error| {
            RecordError::InvalidApplicationId {
                application_id: application_id.to_owned(),
                reason: error.to_string(),
            }
        })?;
        let rec = RecordingStreamBuilder::new(application_id)
            .save(path)
            .map_err(|error| RecordError::Create {
                path: path.to_path_buf(),
                reason: error.to_string(),
            })?;
        // Only the `step` and `time` timelines: no wall-clock `log_time`, whose values would
        // differ on every run and crowd the viewer's timeline picker.
        rec.set_log_time_enabled(false);
        let stream = Stream { rec };
        stream
            .rec
            .log_static("/", &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(|error| log_error("/", error))?;
        Ok(stream)
    }

    pub fn finish(self, path: &Path) -> Result<(), RecordError> {
        self.rec
            .flush_blocking()
            .map_err(|error| RecordError::Flush {
                path: path.to_path_buf(),
                reason: error.to_string(),
            })
        // Dropping `rec` closes the file sink and writes the footer.
    }

    /// Logs `archetype` at `entity`, stamped with `stamp` only (the thread's time is reset
    /// first, so a time left by an earlier call never leaks into this one).
    fn log(
        &self,
        stamp: Stamp,
        entity: &str,
        archetype: &impl AsComponents,
    ) -> Result<(), RecordError> {
        self.rec.reset_time();
        self.rec.set_time_sequence(TIMELINE_STEP, stamp.step);
        if let Some(time_s) = stamp.time_s {
            self.rec.set_duration_secs(TIMELINE_TIME, time_s);
        }
        self.rec
            .log(entity, archetype)
            .map_err(|error| log_error(entity, error))
    }

    pub fn mesh(
        &self,
        stamp: Stamp,
        entity: &str,
        positions_mm: &[[f32; 3]],
        normals: Option<&[[f32; 3]]>,
        triangles: &[[u32; 3]],
        color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        let mut mesh = Mesh3D::new(positions_mm.iter().copied())
            .with_triangle_indices(triangles.iter().copied())
            .with_albedo_factor(color_rgba);
        if let Some(normals) = normals {
            mesh = mesh.with_vertex_normals(normals.iter().copied());
        }
        self.log(stamp, entity, &mesh)
    }

    pub fn transform(
        &self,
        stamp: Stamp,
        entity: &str,
        translation_mm: [f32; 3],
        quaternion_xyzw: [f32; 4],
    ) -> Result<(), RecordError> {
        let transform = Transform3D::from_translation_rotation(
            translation_mm,
            Quaternion::from_xyzw(quaternion_xyzw),
        );
        self.log(stamp, entity, &transform)
    }

    pub fn pinhole(
        &self,
        stamp: Stamp,
        entity: &str,
        focal_px: f32,
        [width_px, height_px]: [u32; 2],
        image_plane_distance_mm: f32,
    ) -> Result<(), RecordError> {
        // Pinhole's default camera axes are RDF: x right, y down, z forward (OpenCV).
        let pinhole = Pinhole::from_focal_length_and_resolution(
            [focal_px, focal_px],
            [width_px as f32, height_px as f32],
        )
        .with_image_plane_distance(image_plane_distance_mm);
        self.log(stamp, entity, &pinhole)
    }

    pub fn axes(&self, stamp: Stamp, entity: &str, length_mm: f32) -> Result<(), RecordError> {
        self.log(stamp, entity, &TransformAxes3D::new(length_mm))
    }

    pub fn image_l8(
        &self,
        stamp: Stamp,
        entity: &str,
        bytes: Vec<u8>,
        size_px: [u32; 2],
    ) -> Result<(), RecordError> {
        self.log(stamp, entity, &Image::from_l8(bytes, size_px))
    }

    pub fn points2d(
        &self,
        stamp: Stamp,
        entity: &str,
        positions_px: &[[f32; 2]],
        radius_px: f32,
        color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        let points = Points2D::new(positions_px.iter().copied())
            .with_radii([radius_px])
            .with_colors([color_rgba]);
        self.log(stamp, entity, &points)
    }

    pub fn points3d(
        &self,
        stamp: Stamp,
        entity: &str,
        positions_mm: &[[f32; 3]],
        radius_mm: f32,
        color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        let points = Points3D::new(positions_mm.iter().copied())
            .with_radii([radius_mm])
            .with_colors([color_rgba]);
        self.log(stamp, entity, &points)
    }

    pub fn line_strip(
        &self,
        stamp: Stamp,
        entity: &str,
        positions_mm: &[[f32; 3]],
        radius_mm: f32,
        color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        let strips = LineStrips3D::new([positions_mm.iter().copied()])
            .with_radii([radius_mm])
            .with_colors([color_rgba]);
        self.log(stamp, entity, &strips)
    }

    pub fn scalar(&self, stamp: Stamp, entity: &str, value: f64) -> Result<(), RecordError> {
        self.log(stamp, entity, &Scalars::single(value))
    }

    pub fn markdown(&self, stamp: Stamp, entity: &str, markdown: &str) -> Result<(), RecordError> {
        self.log(stamp, entity, &TextDocument::from_markdown(markdown))
    }
}

fn log_error(entity: &str, error: impl std::fmt::Display) -> RecordError {
    RecordError::Log {
        entity: entity.to_owned(),
        reason: error.to_string(),
    }
}

/// Decodes every message of the `.rrd` file at `path` and gathers its entities.
pub(super) fn read(path: &Path) -> Result<RecordingSummary, RecordError> {
    let read_error = |reason: String| RecordError::Read {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|error| read_error(error.to_string()))?;
    let messages = DecoderApp::decode_eager(BufReader::new(file))
        .map_err(|error| read_error(format!("not an .rrd stream: {error}")))?;
    let mut summary = RecordingSummary::default();
    for message in messages {
        let message = message.map_err(|error| read_error(error.to_string()))?;
        match message {
            LogMsg::SetStoreInfo(store_info) => {
                summary.application_id = Some(store_info.info.application_id().to_string());
            }
            LogMsg::ArrowMsg(_, arrow_msg) => {
                let chunk = Chunk::from_arrow_msg(&arrow_msg)
                    .map_err(|error| read_error(format!("undecodable chunk: {error}")))?;
                let entity_path = chunk.entity_path().to_string();
                let entity = summary
                    .entities
                    .entry(entity_path.trim_start_matches('/').to_owned())
                    .or_insert_with(EntitySummary::default);
                entity.rows += chunk.num_rows();
                entity
                    .timelines
                    .extend(chunk.timelines().keys().map(|name| name.to_string()));
                entity.archetypes.extend(
                    chunk
                        .component_descriptors()
                        .filter_map(|descriptor| descriptor.archetype)
                        .map(|archetype| archetype.short_name().to_owned()),
                );
            }
            LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    Ok(summary)
}
