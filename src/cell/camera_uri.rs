//! Camera sources by URI, as `geoloop run --camera URI` names them:
//!
//! | URI | source |
//! |---|---|
//! | `genicam:ID?exposure_us=2500` | a GenICam camera (GigE Vision, USB3 Vision) through Aravis (cargo feature `genicam`); keys in [`super::genicam_uri`] |
//! | `v4l2:/dev/video0?size=1280x960` | a V4L2 camera (Linux); size default: the job's |
//! | `folder:DIR` | PNG frames replayed in file-name order ([`ImageFolderSource`]) |
//! | `http://host[:port]/path` | one HTTP GET, one PNG or JPEG frame (IP camera snapshots, `geoloop serve`) |
//!
//! Every source is opened (and an HTTP camera asked whether it answers) before the arm moves.

use std::path::Path;
use std::time::Duration;

use super::fanuc::{CameraError, CameraSource, ImageFolderSource};
use super::genicam_uri::{GenicamUri, parse_genicam_uri};
use super::http_camera::HttpCameraSource;

/// The URI schemes accepted, for error messages.
pub const CAMERA_URI_FORMS: &str = "genicam:ID|first[?exposure_us=N&...], \
     v4l2:/dev/videoN[?size=WxH], folder:DIR or http://host[:port]/path";

/// The frame size a V4L2 camera is asked for where neither the URI nor a job gives one
/// (`geoloop cameras --grab`); the driver picks its nearest.
pub const V4L2_DEFAULT_SIZE_PX: (u32, u32) = (640, 480);

/// How long an HTTP camera may take to answer, per request.
pub const HTTP_CAMERA_TIMEOUT: Duration = Duration::from_secs(10);

/// Why a camera URI could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum CameraUriError {
    /// The URI is not one of the accepted forms: fix it.
    #[error("camera URI \"{uri}\": {detail}; accepted: {}", CAMERA_URI_FORMS)]
    Malformed { uri: String, detail: String },
    /// The source named by a well-formed URI could not be opened (no device, an empty folder,
    /// an HTTP camera that does not answer).
    #[error("camera URI \"{uri}\": {source}")]
    Open {
        uri: String,
        #[source]
        source: CameraError,
    },
    /// The source gives frames of another size than the job says.
    #[error(
        "camera URI \"{uri}\" gives {got_px:?} pixel frames, the job's camera {camera} is {expected_px:?}: fix the job's [[camera]] table or the camera's resolution"
    )]
    Size {
        uri: String,
        camera: usize,
        got_px: (u32, u32),
        expected_px: (u32, u32),
    },
}

/// Opens the camera a URI names. `expected_px` is the frame size the job gives for this
/// camera (`camera` is its index, for messages); relative folders are taken from the current
/// directory.
pub fn open_camera(
    uri: &str,
    camera: usize,
    expected_px: (u32, u32),
) -> Result<Box<dyn CameraSource>, CameraUriError> {
    let source = open_source(uri, Some(expected_px))?;
    let got_px = source.size_px();
    if got_px != expected_px {
        return Err(CameraUriError::Size {
            uri: uri.to_owned(),
            camera,
            got_px,
            expected_px,
        });
    }
    Ok(source)
}

/// Opens the camera a URI names at whatever frame size it gives (a V4L2 camera is asked for
/// the URI's size, else [`V4L2_DEFAULT_SIZE_PX`]): for looking at a camera before a job
/// names its size (`geoloop cameras --grab`).
pub fn open_camera_as_is(uri: &str) -> Result<Box<dyn CameraSource>, CameraUriError> {
    open_source(uri, None)
}

/// The source a URI names; `expected_px`, the job's size, is what a V4L2 camera is asked for
/// without `size=` and what an HTTP camera is checked against.
fn open_source(
    uri: &str,
    expected_px: Option<SizePx>,
) -> Result<Box<dyn CameraSource>, CameraUriError> {
    let malformed = |detail: &str| CameraUriError::Malformed {
        uri: uri.to_owned(),
        detail: detail.to_owned(),
    };
    let open = |source: CameraError| CameraUriError::Open {
        uri: uri.to_owned(),
        source,
    };
    Ok(if let Some(rest) = uri.strip_prefix("folder:") {
        if rest.is_empty() {
            return Err(malformed(
                "folder: needs a folder, e.g. folder:captures/cam0",
            ));
        }
        Box::new(ImageFolderSource::open(Path::new(rest)).map_err(open)?)
    } else if uri.starts_with("http://") || uri.starts_with("https://") {
        Box::new(HttpCameraSource::open(uri, expected_px, HTTP_CAMERA_TIMEOUT).map_err(open)?)
    } else if let Some(rest) = uri.strip_prefix("v4l2:") {
        let (device, size) = parse_v4l2(rest).map_err(|detail| malformed(&detail))?;
        let size = size.or(expected_px).unwrap_or(V4L2_DEFAULT_SIZE_PX);
        open_v4l2(device, size).map_err(open)?
    } else if let Some(rest) = uri.strip_prefix("genicam:") {
        let parsed = parse_genicam_uri(rest).map_err(|detail| malformed(&detail))?;
        open_genicam(uri, &parsed).map_err(open)?
    } else {
        let scheme = uri.split_once(':').map_or(uri, |(scheme, _)| scheme);
        return Err(malformed(&format!("unknown scheme \"{scheme}\"")));
    })
}

#[cfg(feature = "genicam")]
fn open_genicam(_uri: &str, parsed: &GenicamUri) -> Result<Box<dyn CameraSource>, CameraError> {
    Ok(Box::new(super::genicam::GenicamSource::open(parsed)?))
}

#[cfg(not(feature = "genicam"))]
fn open_genicam(uri: &str, _parsed: &GenicamUri) -> Result<Box<dyn CameraSource>, CameraError> {
    Err(CameraError::NotBuilt {
        uri: uri.to_owned(),
        message: "this geoloop was built without GenICam cameras: rebuild it with the cargo \
                  feature genicam (on by default; it needs Aravis: apt-get install \
                  libaravis-dev libusb-1.0-0-dev pkg-config)"
            .into(),
    })
}

/// A frame size, pixels (width, height).
type SizePx = (u32, u32);

/// `/dev/video0?size=1280x960` into the device and the size.
fn parse_v4l2(rest: &str) -> Result<(&str, Option<SizePx>), String> {
    let (device, query) = match rest.split_once('?') {
        Some((device, query)) => (device, Some(query)),
        None => (rest, None),
    };
    if device.is_empty() {
        return Err("v4l2: needs a device, e.g. v4l2:/dev/video0".into());
    }
    let mut size = None;
    for pair in query.into_iter().flat_map(|q| q.split('&')) {
        match pair.split_once('=') {
            Some(("size", value)) => {
                let parsed = value
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
                    .filter(|&(w, h)| w > 0 && h > 0);
                size = Some(parsed.ok_or_else(|| {
                    format!("size={value}: give the frame size as WIDTHxHEIGHT, e.g. size=1280x960")
                })?);
            }
            _ => return Err(format!("unknown option \"{pair}\" (accepted: size=WxH)")),
        }
    }
    Ok((device, size))
}

#[cfg(target_os = "linux")]
fn open_v4l2(device: &str, size: (u32, u32)) -> Result<Box<dyn CameraSource>, CameraError> {
    Ok(Box::new(super::v4l2::V4l2Source::open(
        device, size.0, size.1,
    )?))
}

#[cfg(not(target_os = "linux"))]
fn open_v4l2(device: &str, _size: (u32, u32)) -> Result<Box<dyn CameraSource>, CameraError> {
    Err(CameraError::Device {
        device: device.to_owned(),
        message: "V4L2 cameras exist on Linux only; on this system use http: or folder: cameras"
            .into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v4l2_uris_give_the_device_and_the_size() {
        assert_eq!(
            parse_v4l2("/dev/video0?size=1280x960").unwrap(),
            ("/dev/video0", Some((1280, 960)))
        );
        assert_eq!(parse_v4l2("/dev/video2").unwrap(), ("/dev/video2", None));
        let error = parse_v4l2("/dev/video0?size=big").unwrap_err();
        assert!(error.contains("WIDTHxHEIGHT"), "{error}");
        let error = parse_v4l2("/dev/video0?fps=30").unwrap_err();
        assert!(error.contains("unknown option \"fps=30\""), "{error}");
    }

    #[test]
    fn an_unknown_scheme_is_named_with_the_accepted_forms() {
        let error = open_camera("rtsp://10.0.0.5/stream", 0, (640, 480))
            .err()
            .unwrap()
            .to_string();
        assert!(error.contains("unknown scheme \"rtsp\""), "{error}");
        assert!(error.contains("folder:DIR"), "{error}");
    }

    #[test]
    fn a_malformed_genicam_uri_is_refused_with_the_key_built_or_not() {
        let error = open_camera("genicam:cam?exposure_us=0", 0, (640, 480))
            .err()
            .unwrap()
            .to_string();
        assert!(
            error.starts_with("camera URI \"genicam:cam?exposure_us=0\": exposure_us=0: give"),
            "{error}"
        );
    }

    #[cfg(not(feature = "genicam"))]
    #[test]
    fn a_genicam_uri_without_the_feature_names_the_rebuild() {
        let error = open_camera("genicam:first", 0, (640, 480))
            .err()
            .unwrap()
            .to_string();
        assert!(error.contains("cargo feature genicam"), "{error}");
        assert!(error.contains("libaravis-dev"), "{error}");
    }

    #[test]
    fn a_missing_folder_is_refused_before_anything_moves() {
        let error = open_camera("folder:/nonexistent/geoloop", 1, (640, 480))
            .err()
            .unwrap()
            .to_string();
        assert!(error.contains("/nonexistent/geoloop"), "{error}");
    }
}
