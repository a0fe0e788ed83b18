//! GenICam cameras (GigE Vision, USB3 Vision) as a [`CameraSource`], through Aravis
//! (Debian's `libaravis-0.8`, the `aravis` crate; cargo feature `genicam`).
//!
//! Opening ([`GenicamSource::open`], from a parsed [`GenicamUri`]) applies the URI's settings
//! in the order the features depend on each other: pixel format, binning, region, gain,
//! exposure (auto exposure and auto gain switched off where they are set), then the
//! acquisition: by default a software trigger (`TriggerSelector = FrameStart`,
//! `TriggerMode = On`, `TriggerSource = Software`, acquisition running in `Continuous` mode),
//! so that each capture's `TriggerSoftware` exposes a frame after the request (after the arm
//! stopped and the laser switched) without paying `AcquisitionStart`/`AcquisitionStop` per
//! frame; cameras without `TriggerSoftware` get `AcquisitionMode = SingleFrame` and one
//! `AcquisitionStart` per capture ([`Acquisition`]).
//!
//! Every frame is checked (complete, the size and pixel format set up) and converted to gray
//! ([`super::genicam_pixels`]). A camera that stops answering (its control channel times out)
//! is reported as [`CameraError::StoppedAnswering`] with the camera and the step named, and is
//! not asked again. The exposure is `ExposureTime`, or `ExposureTimeAbs` on older devices (as
//! Aravis's fake camera), within the limits the device gives; closing puts back the exposure
//! and auto exposure it was set up with, stops the acquisition and leaves the camera
//! free-running (triggers off).

use std::ffi::{CStr, c_char};
use std::sync::Mutex;

use aravis::prelude::*;
use aravis::{Auto, Camera, DeviceError, Stream, glib};
use image::GrayImage;

use super::fanuc::{CameraError, CameraSource};
use super::genicam_pixels::{ACCEPTED_PIXEL_FORMATS, PixelFormat, to_gray};
use super::genicam_uri::{Acquisition, GenicamCamera, GenicamUri};

mod settings;
use settings::{
    ExposureControl, exposure_control, select_pixel_format, set_acquisition, set_base_exposure,
    set_gain, set_region,
};

/// Aravis keeps its device lists in global state that is not safe to update from two threads:
/// every listing and every opening holds this lock.
static ARAVIS_LOCK: Mutex<()> = Mutex::new(());

/// Buffers queued on a camera's stream.
const STREAM_BUFFERS: usize = 3;

/// A GenICam camera as Aravis lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GenicamDeviceInfo {
    /// What a `genicam:` URI names it by.
    pub id: String,
    pub vendor: String,
    pub model: String,
    pub serial: String,
    /// `GigEVision` or `USB3Vision`.
    pub protocol: String,
    /// The IP address of a GigE camera, the bus address of a USB3 one.
    pub address: String,
}

/// Every GenICam camera Aravis can see now (GigE Vision cameras that answer discovery on one
/// of this computer's interfaces, USB3 Vision cameras the user may open), sorted by id.
pub fn list_genicam_cameras() -> Vec<GenicamDeviceInfo> {
    let _lock = ARAVIS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: Aravis's device list is global state, and the lock keeps this process to one
    // caller at a time; each string is copied before the list is updated again. A null string
    // (an index past the list) reads as empty.
    let mut devices: Vec<GenicamDeviceInfo> = unsafe {
        aravis_sys::arv_update_device_list();
        let count = aravis_sys::arv_get_n_devices();
        (0..count)
            .map(|i| GenicamDeviceInfo {
                id: c_text(aravis_sys::arv_get_device_id(i)),
                vendor: c_text(aravis_sys::arv_get_device_vendor(i)),
                model: c_text(aravis_sys::arv_get_device_model(i)),
                serial: c_text(aravis_sys::arv_get_device_serial_nbr(i)),
                protocol: c_text(aravis_sys::arv_get_device_protocol(i)),
                address: c_text(aravis_sys::arv_get_device_address(i)),
            })
            .collect()
    };
    devices.sort_by(|a, b| a.id.cmp(&b.id));
    devices
}

/// # Safety
/// `text` is null or a NUL-terminated string that stays valid during the call.
unsafe fn c_text(text: *const c_char) -> String {
    if text.is_null() {
        String::new()
    } else {
        // SAFETY: as the caller promises.
        unsafe { CStr::from_ptr(text) }
            .to_string_lossy()
            .into_owned()
    }
}

/// What a scaled exposure puts back when the scale returns to 1.
#[derive(Debug, Clone, Copy)]
struct ScaledExposure {
    base_us: f64,
    /// The auto exposure mode switched off to scale it, if it was on.
    auto_before: Option<Auto>,
}

/// A GenICam camera (cargo feature `genicam`).
pub struct GenicamSource {
    /// `genicam:ID`, for messages.
    name: String,
    camera: Camera,
    stream: Stream,
    width: u32,
    height: u32,
    pixel_format: PixelFormat,
    acquisition: Acquisition,
    timeout_ms: u64,
    exposure: Option<ExposureControl>,
    exposure_us: Option<f64>,
    scaled: Option<ScaledExposure>,
    /// The step at which the camera stopped answering; nothing is asked of it after.
    lost_at: Option<String>,
}

impl std::fmt::Debug for GenicamSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GenicamSource")
            .field("name", &self.name)
            .field("size_px", &(self.width, self.height))
            .field("pixel_format", &self.pixel_format)
            .field("acquisition", &self.acquisition)
            .field("exposure_us", &self.exposure_us)
            .finish_non_exhaustive()
    }
}

/// A failed Aravis call: a camera that no longer answers its control channel, or another
/// device error (named with the step).
fn classify(name: &str, step: &str, error: &glib::Error) -> CameraError {
    match error.kind::<DeviceError>() {
        Some(DeviceError::Timeout | DeviceError::NotConnected) => CameraError::StoppedAnswering {
            camera: name.to_owned(),
            step: step.to_owned(),
            message: error.message().to_owned(),
        },
        _ => CameraError::Device {
            device: name.to_owned(),
            message: format!("{step}: {}", error.message()),
        },
    }
}

/// A refused setting, named by the URI's key.
fn setting(name: &str, key: &str, message: String) -> CameraError {
    CameraError::Setting {
        camera: name.to_owned(),
        key: key.to_owned(),
        message,
    }
}

/// The camera a URI names, opened (under [`ARAVIS_LOCK`]); its id as listed.
///
/// A GigE camera that answers on a loopback address (Aravis's fake camera, a rehearsal on one
/// computer) is opened by that address: found by its id, Aravis takes the first interface its
/// discovery answered on, which may be another one (`eth0`), and as root it then listens for
/// the stream on that interface's packet socket, which loopback packets never cross.
fn open_device(camera: &GenicamCamera) -> Result<(Camera, String), CameraError> {
    let listed = list_genicam_cameras();
    let (id, device) = match camera {
        GenicamCamera::Id(id) => (id.clone(), listed.iter().find(|d| &d.id == id)),
        GenicamCamera::First => {
            let first = listed.first().ok_or_else(|| CameraError::NoGenicamCamera {
                id: "first".into(),
                message: "Aravis finds no GenICam camera on this computer's interfaces and USB \
                          buses (`arv-tool-0.8` lists the same)"
                    .into(),
            })?;
            (first.id.clone(), Some(first))
        }
    };
    let name = device
        .filter(|d| {
            d.protocol == "GigEVision"
                && d.address
                    .parse::<std::net::Ipv4Addr>()
                    .is_ok_and(|a| a.is_loopback())
        })
        .map_or(id.as_str(), |d| d.address.as_str());
    let opened = {
        let _lock = ARAVIS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        Camera::new(Some(name))
    };
    match opened {
        Ok(camera) => Ok((camera, id)),
        Err(error) => {
            let seen: Vec<&str> = listed.iter().map(|d| d.id.as_str()).collect();
            Err(CameraError::NoGenicamCamera {
                id,
                message: format!(
                    "{}; cameras found: {}",
                    error.message(),
                    if seen.is_empty() {
                        "none".to_owned()
                    } else {
                        seen.join(", ")
                    }
                ),
            })
        }
    }
}

impl GenicamSource {
    /// Opens the camera a `genicam:` URI names and sets it up as the URI asks (the module's
    /// doc); the acquisition runs from here on in trigger mode.
    pub fn open(uri: &GenicamUri) -> Result<Self, CameraError> {
        let (camera, id) = open_device(&uri.camera)?;
        let name = format!("genicam:{id}");
        let pixel_format = select_pixel_format(&camera, &name, uri.pixel_format)?;
        set_region(&camera, &name, uri)?;
        if let Some(gain_db) = uri.gain_db {
            set_gain(&camera, &name, gain_db)?;
        }
        let exposure = exposure_control(&camera);
        let exposure_us = match (uri.exposure_us, &exposure) {
            (Some(requested_us), Some(control)) => {
                set_base_exposure(&camera, &name, control, requested_us)?;
                Some(requested_us)
            }
            (Some(_), None) => {
                return Err(setting(
                    &name,
                    "exposure_us",
                    "the camera has neither ExposureTime nor ExposureTimeAbs".into(),
                ));
            }
            (None, Some(control)) => camera.float(control.feature).ok(),
            (None, None) => None,
        };
        let acquisition = set_acquisition(&camera, &name, uri.acquisition)?;
        let (_, _, width, height) = camera
            .region()
            .map_err(|e| classify(&name, "region read", &e))?;
        let payload = camera
            .payload()
            .map_err(|e| classify(&name, "payload size read", &e))?;
        let stream = camera
            .create_stream()
            .map_err(|e| classify(&name, "stream creation", &e))?;
        for _ in 0..STREAM_BUFFERS {
            stream.push_buffer(aravis::Buffer::new_allocate(payload as usize));
        }
        if acquisition == Acquisition::Trigger {
            camera
                .start_acquisition()
                .map_err(|e| classify(&name, "acquisition start", &e))?;
        }
        Ok(Self {
            name,
            camera,
            stream,
            width: width.max(0) as u32,
            height: height.max(0) as u32,
            pixel_format,
            acquisition,
            timeout_ms: uri.timeout_ms,
            exposure,
            exposure_us,
            scaled: None,
            lost_at: None,
        })
    }

    /// `genicam:ID`, the id as Aravis lists the camera.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The pixel format the camera sends.
    pub fn pixel_format(&self) -> PixelFormat {
        self.pixel_format
    }

    /// How each frame is asked for.
    pub fn acquisition(&self) -> Acquisition {
        self.acquisition
    }

    /// The exposure set now, µs, where the camera has an exposure feature.
    pub fn exposure_us(&self) -> Option<f64> {
        self.exposure_us
    }

    /// A failed call classified; a camera that stopped answering is marked lost.
    fn fail(&mut self, step: &str, error: &glib::Error) -> CameraError {
        let failure = classify(&self.name, step, error);
        if matches!(failure, CameraError::StoppedAnswering { .. }) {
            self.lost_at = Some(step.to_owned());
        }
        failure
    }

    /// The frame a trigger or an acquisition start asked for, waited for.
    fn wait_for_frame(&mut self, step: &str) -> Result<aravis::Buffer, CameraError> {
        let exposure_ms = self.exposure_us.map_or(0, |us| (us / 1000.0).ceil() as u64);
        let timeout_ms = self.timeout_ms + exposure_ms;
        if let Some(buffer) = self.stream.timeout_pop_buffer(timeout_ms * 1000) {
            return Ok(buffer);
        }
        // No frame: a camera that still answers a register read missed one frame; one that
        // does not is gone.
        if let Err(error) = self.camera.integer("Width") {
            let failure = self.fail("frame wait", &error);
            if matches!(failure, CameraError::StoppedAnswering { .. }) {
                return Err(failure);
            }
        }
        Err(CameraError::FrameTimeout {
            camera: self.name.clone(),
            step: step.to_owned(),
            timeout_ms,
        })
    }

    /// A received buffer as a gray frame of the size and format set up.
    fn convert(&self, buffer: &aravis::Buffer) -> Result<GrayImage, CameraError> {
        let device_error = |message: String| CameraError::Device {
            device: self.name.clone(),
            message,
        };
        if buffer.status() != aravis::BufferStatus::Success {
            return Err(device_error(format!(
                "frame {} arrived incomplete ({:?}): a retry may help; lasting, check the \
                 network (packet size, bandwidth)",
                buffer.frame_id(),
                buffer.status()
            )));
        }
        let size_px = (buffer.image_width(), buffer.image_height());
        if size_px != (self.width as i32, self.height as i32) {
            return Err(device_error(format!(
                "a frame of {}x{} pixels, the camera was set up for {}x{}",
                size_px.0, size_px.1, self.width, self.height
            )));
        }
        let code = buffer.image_pixel_format().raw();
        let Some(format) = PixelFormat::from_pfnc(code) else {
            return Err(CameraError::UnsupportedFormat {
                device: self.name.clone(),
                format: format!("PFNC {code:#010x}"),
                accepted: ACCEPTED_PIXEL_FORMATS.into(),
            });
        };
        let data = buffer.image_data();
        let (padding_x, _) = buffer.image_padding();
        let bytes_per_line = self.width as usize * format.bytes_per_pixel() + padding_x as usize;
        to_gray(format, &data, self.width, self.height, bytes_per_line).ok_or_else(|| {
            device_error(format!(
                "a {} frame of {} bytes is short for {}x{} pixels",
                format.name(),
                data.len(),
                self.width,
                self.height
            ))
        })
    }

    /// The exposure feature's value now, µs.
    fn read_exposure_us(&mut self, control: &ExposureControl) -> Result<f64, CameraError> {
        self.camera
            .float(control.feature)
            .map_err(|e| self.fail("exposure read", &e))
    }

    /// The camera's auto exposure switched off where it is on; what it was.
    fn switch_auto_exposure_off(&mut self) -> Result<Option<Auto>, CameraError> {
        if !self.camera.is_exposure_auto_available().unwrap_or(false) {
            return Ok(None);
        }
        match self.camera.exposure_time_auto() {
            Ok(Auto::Off) | Err(_) => Ok(None),
            Ok(mode) => {
                self.camera
                    .set_exposure_time_auto(Auto::Off)
                    .map_err(|e| self.fail("auto exposure off", &e))?;
                Ok(Some(mode))
            }
        }
    }
}

impl CameraSource for GenicamSource {
    fn capture(&mut self) -> Result<GrayImage, CameraError> {
        if let Some(step) = &self.lost_at {
            return Err(CameraError::StoppedAnswering {
                camera: self.name.clone(),
                step: step.clone(),
                message: "not asked again: reconnect the camera and restart".into(),
            });
        }
        // A frame that came late for an earlier capture is not this capture's.
        for _ in 0..STREAM_BUFFERS {
            match self.stream.try_pop_buffer() {
                Some(stale) => self.stream.push_buffer(stale),
                None => break,
            }
        }
        let step = match self.acquisition {
            Acquisition::Trigger => {
                let fired = self.camera.software_trigger();
                fired.map_err(|e| self.fail("software trigger", &e))?;
                "software trigger"
            }
            Acquisition::SingleFrame => {
                let started = self.camera.start_acquisition();
                started.map_err(|e| self.fail("acquisition start", &e))?;
                "acquisition start"
            }
        };
        let frame = self.wait_for_frame(step);
        if self.acquisition == Acquisition::SingleFrame && self.lost_at.is_none() {
            let _ = self.camera.stop_acquisition();
        }
        let buffer = frame?;
        let gray = self.convert(&buffer);
        self.stream.push_buffer(buffer);
        gray
    }

    fn size_px(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn set_exposure_scale(&mut self, scale: f64) -> Result<bool, CameraError> {
        let Some(control) = self.exposure.clone() else {
            return Ok(false);
        };
        let base_us = match self.scaled {
            Some(scaled) => scaled.base_us,
            None if scale == 1.0 => return Ok(true),
            None => self.read_exposure_us(&control)?,
        };
        let target_us = base_us * scale;
        if !(control.min_us..=control.max_us).contains(&target_us) {
            return Err(CameraError::ExposureOutOfRange {
                camera: self.name.clone(),
                control: control.feature.into(),
                requested_us: target_us,
                min_us: control.min_us,
                max_us: control.max_us,
            });
        }
        if self.scaled.is_none() {
            let auto_before = self.switch_auto_exposure_off()?;
            self.scaled = Some(ScaledExposure {
                base_us,
                auto_before,
            });
        }
        let set = self.camera.set_float(control.feature, target_us);
        set.map_err(|e| self.fail("exposure setting", &e))?;
        self.exposure_us = Some(target_us);
        if scale == 1.0 {
            // Back at the base: nothing left to restore after the auto mode.
            let auto_before = self.scaled.take().and_then(|s| s.auto_before);
            if let Some(mode) = auto_before {
                let restored = self.camera.set_exposure_time_auto(mode);
                restored.map_err(|e| self.fail("auto exposure restored", &e))?;
            }
        }
        Ok(true)
    }
}

impl Drop for GenicamSource {
    fn drop(&mut self) {
        if self.lost_at.is_some() {
            return;
        }
        // Best effort: the camera may be switched off by now.
        if self.scaled.is_some() {
            let _ = self.set_exposure_scale(1.0);
        }
        if self.acquisition == Acquisition::Trigger {
            let _ = self.camera.stop_acquisition();
            let _ = self.camera.clear_triggers();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pixel_format_codes_are_aravis_s() {
        for (format, code) in [
            (PixelFormat::Mono8, aravis_sys::ARV_PIXEL_FORMAT_MONO_8),
            (PixelFormat::Mono16, aravis_sys::ARV_PIXEL_FORMAT_MONO_16),
            (
                PixelFormat::BayerRg8,
                aravis_sys::ARV_PIXEL_FORMAT_BAYER_RG_8,
            ),
            (
                PixelFormat::BayerGr8,
                aravis_sys::ARV_PIXEL_FORMAT_BAYER_GR_8,
            ),
            (
                PixelFormat::BayerGb8,
                aravis_sys::ARV_PIXEL_FORMAT_BAYER_GB_8,
            ),
            (
                PixelFormat::BayerBg8,
                aravis_sys::ARV_PIXEL_FORMAT_BAYER_BG_8,
            ),
            (PixelFormat::Rgb8, aravis_sys::ARV_PIXEL_FORMAT_RGB_8_PACKED),
            (PixelFormat::Bgr8, aravis_sys::ARV_PIXEL_FORMAT_BGR_8_PACKED),
        ] {
            assert_eq!(format.pfnc(), code, "{format:?}");
        }
    }

    #[test]
    fn an_unknown_camera_id_is_named_with_the_cameras_found() {
        let error = GenicamSource::open(&GenicamUri {
            camera: GenicamCamera::Id("Nobody-There-99".into()),
            ..crate::cell::genicam_uri::parse_genicam_uri("first").unwrap()
        })
        .unwrap_err();
        let text = error.to_string();
        assert!(
            text.starts_with("no GenICam camera Nobody-There-99: ")
                && text.contains("; cameras found: "),
            "{text}"
        );
    }
}
