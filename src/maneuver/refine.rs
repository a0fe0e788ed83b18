//! Local correction of the path (camera-space manipulation's "skewing" towards the maneuver's
//! own configurations; the paper's eq 1, 2 views, its ref. [6]). One set of views per camera
//! absorbs one average map between the nominal kinematics and camera space, but the arm's
//! geometric errors move the tool point by amounts that change with the wrist's configuration
//! along the path (on the twin, 0.35 mm over the 30 mm square with the errors doubled). So,
//! after the mapping, the arm visits poses of the mapped path lifted a few mm off the surface,
//! process off; the cameras see the markers; each marker is located by eq 3 with the calibrated
//! views, and its offset from the nominal forward kinematics of the joints read back is the
//! local error the views did not absorb. Every path pose is shifted by the negative of the
//! offset interpolated along the path (arc length, nominal only), so that the tool point lands
//! where camera space puts the path. Only images and the nominal kinematics are used.

use nalgebra::{Isometry3, Point2, Point3, Translation3, Vector3};

use crate::cell::{Active, Cell, CellSession, JointsRad};
use crate::plan::ToolPose;
use crate::vision::{BlobDetector, ViewParams, identify_markers, locate, locate_flattened};

use super::calibrate::{CameraView, assign_by_prediction_with, move_to};
use super::motion::{solve_tool_pose, with_fixed_yaw};
use super::settings::ManeuverSettings;
use super::{ManeuverError, ManeuverObserver, Step};

/// How the path is corrected locally.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalCorrection {
    /// Arc length between the visited path poses, mm (the first and last are always visited).
    pub spacing_mm: f64,
    /// Height of the visited poses above the path, along the tool axis, mm.
    pub lift_mm: f64,
}

impl Default for LocalCorrection {
    fn default() -> Self {
        Self {
            spacing_mm: 5.0,
            lift_mm: 3.0,
        }
    }
}

/// The offsets measured at the visited poses.
#[derive(Debug, Clone, PartialEq)]
pub struct PathCorrection {
    /// Arc length of each visited pose along the path, mm.
    pub visited_s_mm: Vec<f64>,
    /// Marker offset (camera space located minus nominal FK), base frame, mm, per visit.
    pub offsets_in_base: Vec<Vector3<f64>>,
    /// The corrected tool poses (same order as the input).
    pub tool_poses: Vec<ToolPose>,
}

/// The pose `height_mm` above `pose` along its tool axis (tool z points into the surface).
fn raised(pose: &Isometry3<f64>, height_mm: f64) -> Isometry3<f64> {
    let up = pose.rotation * -Vector3::z();
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + up * height_mm),
        pose.rotation,
    )
}

/// Offset at arc length `s_mm`, linear between the visits (held beyond the ends).
fn interpolate(visited_s_mm: &[f64], offsets: &[Vector3<f64>], s_mm: f64) -> Vector3<f64> {
    match visited_s_mm.iter().position(|&v| v >= s_mm) {
        None => offsets.last().copied().unwrap_or_else(Vector3::zeros),
        Some(0) => offsets[0],
        Some(k) => {
            let (s0, s1) = (visited_s_mm[k - 1], visited_s_mm[k]);
            let t = if s1 > s0 {
                (s_mm - s0) / (s1 - s0)
            } else {
                1.0
            };
            offsets[k - 1] * (1.0 - t) + offsets[k] * t
        }
    }
}

/// Visit poses of the path, measure the markers' local offsets, return home, and shift every
/// tool pose by the negative interpolated offset. Poses where fewer than two markers are
/// located give no offset; with none at all the path is returned unchanged.
pub fn correct_path<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    correction: &LocalCorrection,
    views: &[CameraView],
    home_rad: &JointsRad,
    tool_poses: &[ToolPose],
    observer: &mut dyn ManeuverObserver,
) -> Result<PathCorrection, ManeuverError> {
    let mut s_mm = Vec::with_capacity(tool_poses.len());
    let mut total = 0.0;
    for (index, pose) in tool_poses.iter().enumerate() {
        if index > 0 {
            total += (pose.base_from_tcp.translation.vector
                - tool_poses[index - 1].base_from_tcp.translation.vector)
                .norm();
        }
        s_mm.push(total);
    }
    let mut chosen: Vec<usize> = Vec::new();
    let spacing = correction.spacing_mm.max(0.1);
    for (index, &s) in s_mm.iter().enumerate() {
        let next = chosen.last().map_or(0.0, |&k| s_mm[k] + spacing);
        if chosen.is_empty() || s >= next {
            chosen.push(index);
        }
    }
    if let (Some(&last), Some(_)) = (chosen.last(), tool_poses.last())
        && last + 1 < tool_poses.len()
    {
        chosen.push(tool_poses.len() - 1);
    }
    // The visited poses as the path will be executed (fixed yaw), lifted; all solved first.
    let executed = if settings.motion.fixed_tool_yaw {
        with_fixed_yaw(tool_poses)
    } else {
        tool_poses.to_vec()
    };
    let mut targets = Vec::with_capacity(chosen.len());
    let mut previous = *home_rad;
    for (n, &index) in chosen.iter().enumerate() {
        let pose = raised(&executed[index].base_from_tcp, correction.lift_mm);
        let joints = solve_tool_pose(
            &settings.arm,
            &settings.tool,
            &settings.limits,
            &pose,
            &previous,
            || format!("local correction pose {} of {}", n + 1, chosen.len()),
        )?;
        targets.push(joints);
        previous = joints;
    }
    let detector = BlobDetector::new(settings.marker_detector.clone()).map_err(|source| {
        ManeuverError::Detection {
            step: "local correction",
            camera: 0,
            source,
        }
    })?;
    let markers: Vec<Point3<f64>> = settings
        .marker_layout
        .markers()
        .iter()
        .map(|m| m.position_in_flange)
        .collect();
    let mut visited_s_mm = Vec::new();
    let mut offsets = Vec::new();
    let mut current = session
        .read_joints()
        .map_err(ManeuverError::cell("local correction: read joints"))?;
    for (n, (target, &index)) in targets.iter().zip(&chosen).enumerate() {
        move_to(
            session,
            settings,
            &current,
            target,
            "local correction: move",
        )?;
        current = session
            .read_joints()
            .map_err(ManeuverError::cell("local correction: read joints"))?;
        let base_from_flange = settings.arm.base_from_flange(&current);
        // Per camera, the pixel of each marker (None: not found there).
        let mut marker_pixels: Vec<Vec<Option<Point2<f64>>>> = Vec::with_capacity(views.len());
        for (camera, view) in views.iter().enumerate() {
            let frame = session
                .capture(camera)
                .map_err(ManeuverError::cell("local correction: capture"))?;
            let detection = detector
                .detect(&frame)
                .map_err(|source| ManeuverError::Detection {
                    step: "local correction",
                    camera,
                    source,
                })?;
            let blobs: Vec<Point2<f64>> = detection.blobs.iter().map(|b| b.centroid_px).collect();
            let assigned = assign_by_prediction_with(
                &|p: &Point3<f64>| view.project(p),
                &base_from_flange,
                &blobs,
                &markers,
            )
            .or_else(|| {
                identify_markers(
                    &settings.marker_layout,
                    &detection.blobs,
                    &settings.identification,
                )
                .ok()
                .map(|found| {
                    found
                        .observations
                        .iter()
                        .map(|o| (o.marker_in_flange, o.pixel_px))
                        .collect()
                })
            })
            .unwrap_or_default();
            marker_pixels.push(
                markers
                    .iter()
                    .map(|m| {
                        assigned
                            .iter()
                            .find(|(a, _)| (a - m).norm() < 1e-9)
                            .map(|(_, p)| *p)
                    })
                    .collect(),
            );
        }
        let mut sum = Vector3::zeros();
        let mut count = 0usize;
        for (k, marker) in markers.iter().enumerate() {
            let pixels: Option<Vec<Point2<f64>>> = marker_pixels
                .iter()
                .map(|per_marker| per_marker[k])
                .collect();
            let Some(pixels) = pixels else { continue };
            if let Some(located) = locate_marker(views, &pixels, settings) {
                sum += located - (base_from_flange * marker).coords;
                count += 1;
            }
        }
        if count >= 2 {
            visited_s_mm.push(s_mm[index]);
            offsets.push(sum / count as f64);
        }
        observer.progress(Step::Correct, n + 1, targets.len());
    }
    move_to(
        session,
        settings,
        &current,
        home_rad,
        "local correction: return home",
    )?;
    let corrected = tool_poses
        .iter()
        .zip(&s_mm)
        .map(|(pose, &s)| {
            if offsets.is_empty() {
                return *pose;
            }
            let offset = interpolate(&visited_s_mm, &offsets, s);
            let mut out = *pose;
            out.base_from_tcp.translation.vector -= offset;
            out
        })
        .collect();
    Ok(PathCorrection {
        visited_s_mm,
        offsets_in_base: offsets,
        tool_poses: corrected,
    })
}

/// A marker located by eq 3 from its pixel in every camera (`None`: eq 3 failed).
fn locate_marker(
    views: &[CameraView],
    pixels: &[Point2<f64>],
    settings: &ManeuverSettings,
) -> Option<Vector3<f64>> {
    let flattened: Option<Vec<_>> = views
        .iter()
        .map(|view| match view {
            CameraView::Flattened(view) => Some(*view),
            CameraView::Orthographic(_) => None,
        })
        .collect();
    let point = match flattened {
        Some(flat) => {
            locate_flattened(&flat, pixels, &settings.flattening)
                .ok()?
                .point_in_base
        }
        None => {
            let params: Vec<ViewParams> = views.iter().map(|v| *v.params()).collect();
            locate(&params, pixels).ok()?.point_in_base
        }
    };
    Some(point.coords)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_between_visits_and_held_beyond() {
        let s = [0.0, 10.0, 20.0];
        let o = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1.0, 2.0, 0.0),
        ];
        assert!((interpolate(&s, &o, 5.0) - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((interpolate(&s, &o, 15.0) - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((interpolate(&s, &o, 30.0) - o[2]).norm() < 1e-12);
        assert!((interpolate(&s, &o, -1.0) - o[0]).norm() < 1e-12);
    }
}
