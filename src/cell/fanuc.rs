//! `FanucCell`: a real cell behind the [`Cell`] trait: a Fanuc R-30iB Plus controller over RMI
//! (the same [`RmiLink`] the twin is driven through) and camera sources.
//!
//! Camera sources implement [`CameraSource`]. Shipped: [`ImageFolderSource`], which replays
//! PNG frames from a folder in file-name order (captured sessions, tests),
//! [`super::HttpCameraSource`] (an IP camera's `http://` snapshot URL, or `geoloop serve`'s),
//! on Linux `super::v4l2::V4l2Source` (a V4L2 camera through plain ioctls), and with the cargo
//! feature `genicam` `super::genicam::GenicamSource` (GigE Vision and USB3 Vision cameras
//! through Aravis). The last two take an exposure setting
//! ([`CameraSource::set_exposure_scale`]), which the cell's [`Cell::set_exposure_scale`]
//! passes on.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use image::GrayImage;

use super::rmi_link::{RmiLink, check_joint_limits};
use super::{Cell, CellDescription, CellError, ExecutionReport, Frame, JointTrajectory, JointsRad};
use crate::rmi::{ClientConfig, Term};
use crate::robot::JointLimits;

/// Why a camera source gave no frame.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// The folder could not be listed: check the path and its permissions.
    #[error("cannot read the image folder {folder}: {message}")]
    Folder { folder: PathBuf, message: String },
    /// The folder holds no `.png` file: put the frames there (any names; they replay in name
    /// order).
    #[error("the image folder {folder} holds no .png frames: at least one is needed")]
    EmptyFolder { folder: PathBuf },
    /// A frame is not a readable PNG: replace or remove the file. The source moves past it.
    #[error("frame {file} is not a readable PNG: {message}")]
    BadFrame { file: PathBuf, message: String },
    /// A frame's size differs from the first frame's: all frames of a camera must share one size.
    #[error("frame {file} is {got_px:?} pixels, the camera's frames are {expected_px:?}")]
    SizeMismatch {
        file: PathBuf,
        got_px: (u32, u32),
        expected_px: (u32, u32),
    },
    /// Every frame has been replayed: add frames or replay fewer captures.
    #[error("the image folder {folder} has no frame left: all {count} were replayed")]
    Exhausted { folder: PathBuf, count: usize },
    /// A device camera failed (driver message).
    #[error("camera device {device}: {message}")]
    Device { device: String, message: String },
    /// The camera device cannot be opened: check the path (`ls /dev/video*`), that the camera
    /// is plugged in, and that the user may open it (group `video`).
    #[error("no camera device {device}: {message}; give a V4L2 capture node such as /dev/video0")]
    NoDevice { device: String, message: String },
    /// The device is not a V4L2 video capture node (a metadata or output node, not a camera):
    /// `v4l2-ctl --list-devices` shows which node captures.
    #[error("{device} is not a V4L2 capture device: {detail}")]
    NotCapture { device: String, detail: String },
    /// The camera offers none of the pixel formats geoloop converts to gray. Set the camera
    /// to one of them (`v4l2-ctl --list-formats`).
    #[error("{device} delivers {format} frames; accepted: {accepted}")]
    UnsupportedFormat {
        device: String,
        format: String,
        accepted: String,
    },
    /// The camera URL is not an `http://host[:port]/path` snapshot URL (https, another scheme,
    /// no host, a bad port, credentials in it): fix the URL.
    #[error("camera URL {url:?}: {message}; accepted: http://host[:port]/path")]
    BadUrl { url: String, message: String },
    /// The camera did not answer in time, refused the connection, or answered something that
    /// is not a frame: check that it is on and the URL is its snapshot URL. A retry may help.
    #[error("camera {url}: {message}")]
    Http { url: String, message: String },
    /// The camera answered with another HTTP status than 200: a 4xx means the URL names no
    /// snapshot there (fix the path), a 5xx a camera in trouble (retry).
    #[error(
        "camera {url} answered HTTP {status} {reason}{}: a snapshot URL answers 200 with one frame",
        if body.is_empty() { String::new() } else { format!(" ({body})") }
    )]
    HttpStatus {
        url: String,
        status: u16,
        reason: String,
        /// The first line of the answer's body (what the camera said), at most 200 characters.
        body: String,
    },
    /// No GenICam camera has this id, or none was found for `genicam:first`: `geoloop cameras`
    /// (or `arv-tool-0.8`) lists the ids; a GigE camera must be on the subnet of one of this
    /// computer's interfaces, a USB3 camera readable by the user (Aravis's udev rules).
    #[error("no GenICam camera {id}: {message}")]
    NoGenicamCamera { id: String, message: String },
    /// The camera refused a setting the URI asks for, or lacks the feature: fix the URI's
    /// key (the message names it and what the camera accepts).
    #[error("camera {camera}: {key}: {message}")]
    Setting {
        camera: String,
        key: String,
        message: String,
    },
    /// An exposure outside the camera's own limits (read from the device): ask for less
    /// shortening or lengthening, or set the camera's base exposure (`exposure_us`) further
    /// from the limit.
    #[error(
        "camera {camera}: exposure {requested_us} µs is outside what its {control} accepts: \
         {min_us} to {max_us} µs"
    )]
    ExposureOutOfRange {
        camera: String,
        control: String,
        requested_us: f64,
        min_us: f64,
        max_us: f64,
    },
    /// The camera stopped answering (unplugged, powered off, its network down): check it and
    /// reconnect; nothing more can be read from it.
    #[error("camera {camera} stopped answering at the {step}: {message}")]
    StoppedAnswering {
        camera: String,
        step: String,
        message: String,
    },
    /// The camera answers but sent no (complete) frame in time: a retry may help; a lasting
    /// one asks for a longer `timeout_ms` or a look at the network's packet size.
    #[error("camera {camera}: no frame within {timeout_ms} ms of the {step}")]
    FrameTimeout {
        camera: String,
        step: String,
        timeout_ms: u64,
    },
    /// The URI names a kind of camera this build of geoloop leaves out: rebuild it with the
    /// cargo feature the message names.
    #[error("camera URI {uri}: {message}")]
    NotBuilt { uri: String, message: String },
}

impl CameraError {
    /// The same failure as the cell reports it: a bad or missing frame, or a camera that does
    /// not answer, may be followed by a good one (retry); a missing folder, an exhausted
    /// replay, a bad URL or a URL that names nothing (HTTP 4xx) will not.
    pub fn into_cell_error(self, camera: usize) -> CellError {
        self.into_cell_error_of(format!("capture from camera {camera}"))
    }

    /// The same failure as the cell reports it, for `operation` ("capture from camera 1",
    /// "set the exposure of camera 0"); a camera that stopped answering is lost.
    pub fn into_cell_error_of(self, operation: String) -> CellError {
        let detail = self.to_string();
        match self {
            CameraError::BadFrame { .. }
            | CameraError::SizeMismatch { .. }
            | CameraError::Device { .. }
            | CameraError::Http { .. }
            | CameraError::FrameTimeout { .. } => CellError::Retry { operation, detail },
            CameraError::HttpStatus { status, .. } if status >= 500 => {
                CellError::Retry { operation, detail }
            }
            CameraError::StoppedAnswering { .. } => CellError::Lost { operation, detail },
            CameraError::Folder { .. }
            | CameraError::EmptyFolder { .. }
            | CameraError::Exhausted { .. }
            | CameraError::NoDevice { .. }
            | CameraError::NotCapture { .. }
            | CameraError::UnsupportedFormat { .. }
            | CameraError::BadUrl { .. }
            | CameraError::HttpStatus { .. }
            | CameraError::NoGenicamCamera { .. }
            | CameraError::Setting { .. }
            | CameraError::ExposureOutOfRange { .. }
            | CameraError::NotBuilt { .. } => CellError::InvalidRequest { operation, detail },
        }
    }
}

/// A camera of a real cell.
pub trait CameraSource {
    /// The next frame, 8-bit gray, pixels u right, v down.
    fn capture(&mut self) -> Result<GrayImage, CameraError>;
    /// The frame size, pixels (width, height).
    fn size_px(&self) -> (u32, u32);
    /// Set the exposure to `scale` times the one the source was set up with (1 restores it,
    /// and whatever was switched off to change it, such as auto exposure) for the frames
    /// captured after; returns whether the source applied it. `false` (the default): the
    /// source takes no exposure setting (folders, HTTP snapshots).
    fn set_exposure_scale(&mut self, scale: f64) -> Result<bool, CameraError> {
        let _ = scale;
        Ok(false)
    }
}

/// Replays the PNG frames of a folder in file-name order, one per capture (colour frames are
/// converted to gray).
#[derive(Debug, Clone)]
pub struct ImageFolderSource {
    folder: PathBuf,
    files: Vec<PathBuf>,
    next: usize,
    size_px: (u32, u32),
}

impl ImageFolderSource {
    /// Lists the folder's `.png` files (case-insensitive extension); the first frame's header
    /// gives the size.
    pub fn open(folder: impl AsRef<Path>) -> Result<Self, CameraError> {
        let folder = folder.as_ref().to_path_buf();
        let listing = std::fs::read_dir(&folder).map_err(|e| CameraError::Folder {
            folder: folder.clone(),
            message: e.to_string(),
        })?;
        let mut files: Vec<PathBuf> = listing
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|path| {
                path.is_file()
                    && path
                        .extension()
                        .is_some_and(|ext| ext.eq_ignore_ascii_case("png"))
            })
            .collect();
        files.sort();
        let Some(first) = files.first() else {
            return Err(CameraError::EmptyFolder { folder });
        };
        let size_px = image::image_dimensions(first).map_err(|e| CameraError::BadFrame {
            file: first.clone(),
            message: e.to_string(),
        })?;
        Ok(Self {
            folder,
            files,
            next: 0,
            size_px,
        })
    }

    /// The frames, in replay order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl CameraSource for ImageFolderSource {
    fn capture(&mut self) -> Result<GrayImage, CameraError> {
        let Some(file) = self.files.get(self.next).cloned() else {
            return Err(CameraError::Exhausted {
                folder: self.folder.clone(),
                count: self.files.len(),
            });
        };
        self.next += 1;
        let frame = image::open(&file)
            .map_err(|e| CameraError::BadFrame {
                file: file.clone(),
                message: e.to_string(),
            })?
            .to_luma8();
        if frame.dimensions() != self.size_px {
            return Err(CameraError::SizeMismatch {
                file,
                got_px: frame.dimensions(),
                expected_px: self.size_px,
            });
        }
        Ok(frame)
    }

    fn size_px(&self) -> (u32, u32) {
        self.size_px
    }
}

/// A real cell: an RMI controller and cameras.
pub struct FanucCell {
    name: String,
    link: RmiLink,
    cameras: Vec<Box<dyn CameraSource>>,
    laser_dout: u32,
    limits: JointLimits,
    speed_override_percent: Option<u32>,
}

impl std::fmt::Debug for FanucCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FanucCell")
            .field("name", &self.name)
            .field("controller", &self.link.controller())
            .field("cameras", &self.cameras.len())
            .field("laser_dout", &self.laser_dout)
            .finish()
    }
}

impl FanucCell {
    /// A cell whose controller's RMI startup port is `controller` (port 16001 on a real
    /// R-30iB Plus), with `cameras` in order and the laser on digital output `laser_dout`.
    /// Nothing is opened until [`Cell::connect`].
    pub fn new(
        controller: SocketAddr,
        cameras: Vec<Box<dyn CameraSource>>,
        laser_dout: u32,
        client: ClientConfig,
    ) -> Self {
        Self {
            name: format!("fanuc {controller}"),
            link: RmiLink::new(controller, client),
            cameras,
            laser_dout,
            limits: JointLimits::arcmate_100ib(),
            speed_override_percent: None,
        }
    }

    /// The joint limits every trajectory is checked against before it is sent (default: the
    /// ArcMate 100iB's; a job's arm gives its own).
    pub fn set_joint_limits(&mut self, limits: JointLimits) {
        self.limits = limits;
    }

    /// The controller's speed override, percent (FRC_SetOverRide), set on activation, before
    /// any motion; `None` (the default) leaves the controller's own.
    pub fn set_speed_override(&mut self, percent: Option<u32>) {
        self.speed_override_percent = percent;
    }

    /// The waypoints the controller confirmed in the last trajectory sent, also when it failed.
    pub fn last_waypoints_done(&self) -> usize {
        self.link.last_waypoints_done()
    }

    /// Blending between streamed waypoints (the last is FINE); default CNT 1.
    pub fn set_blend(&mut self, blend: Term) {
        self.link.blend = blend;
    }

    /// The digital output the waypoints' process flags switch (torch, laser cutter); default
    /// `None`: the flags are not switched and trajectories stream in one piece.
    pub fn set_process_dout(&mut self, dout: Option<u32>) {
        self.link.process_dout = dout;
    }
}

impl FanucCell {
    /// Camera `camera`'s source, or the request refused with the cameras there are.
    fn camera_source(
        &mut self,
        camera: usize,
        operation: &str,
    ) -> Result<&mut Box<dyn CameraSource>, CellError> {
        let count = self.cameras.len();
        self.cameras
            .get_mut(camera)
            .ok_or_else(|| CellError::InvalidRequest {
                operation: operation.into(),
                detail: format!("camera {camera} does not exist: the cell has cameras 0..{count}"),
            })
    }
}

impl Cell for FanucCell {
    fn connect(&mut self) -> Result<(), CellError> {
        self.link.connect()
    }

    fn activate(&mut self) -> Result<(), CellError> {
        self.link.activate()?;
        match self.speed_override_percent {
            Some(percent) => self.link.set_speed_override(percent),
            None => Ok(()),
        }
    }

    fn deactivate(&mut self) -> Result<(), CellError> {
        self.link.deactivate()
    }

    fn disconnect(&mut self) -> Result<(), CellError> {
        self.link.disconnect()
    }

    fn describe(&self) -> CellDescription {
        CellDescription {
            name: self.name.clone(),
            camera_sizes_px: self.cameras.iter().map(|c| c.size_px()).collect(),
            laser_dout: self.laser_dout,
        }
    }

    fn capture(&mut self, camera: usize) -> Result<Frame, CellError> {
        let source = self.camera_source(camera, "capture")?;
        source.capture().map_err(|e| e.into_cell_error(camera))
    }

    /// Through the camera source: GenICam and V4L2 cameras take it (within their own limits),
    /// folders and HTTP snapshots do not (`false`).
    fn set_exposure_scale(&mut self, camera: usize, scale: f64) -> Result<bool, CellError> {
        let source = self.camera_source(camera, "set exposure")?;
        source
            .set_exposure_scale(scale)
            .map_err(|e| e.into_cell_error_of(format!("set the exposure of camera {camera}")))
    }

    fn read_joints(&mut self) -> Result<JointsRad, CellError> {
        self.link.read_joints()
    }

    fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
        self.link.write_output(dout, on)
    }

    fn write_group_output(&mut self, port: u32, value: u32) -> Result<(), CellError> {
        self.link.write_group_output(port, value)
    }

    fn read_group_input(&mut self, port: u32) -> Result<u32, CellError> {
        self.link.read_group_input(port)
    }

    fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
        check_joint_limits(trajectory, &self.limits)?;
        self.link.execute(trajectory)
    }

    fn stop(&mut self) -> Result<(), CellError> {
        self.link.stop()
    }
}
