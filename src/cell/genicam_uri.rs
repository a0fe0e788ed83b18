//! `genicam:` camera URIs: which GenICam camera (GigE Vision, USB3 Vision) and how to set it up,
//! parsed whether or not geoloop was built with the cargo feature `genicam` (a build without
//! it refuses a well-formed URI with the rebuild to make, and a malformed one as malformed).
//!
//! `genicam:ID[?key=value&...]`, ID as `geoloop cameras` (or `arv-tool-0.8`) lists it
//! (`Basler-21234567`, `Aravis-Fake-GV01`), a GigE camera's IP address, or `first`:
//!
//! | key | value | sets |
//! |---|---|---|
//! | `exposure_us` | microseconds, > 0 | `ExposureTime` (or `ExposureTimeAbs`), auto exposure off |
//! | `gain_db` | decibels | `Gain`, auto gain off |
//! | `pixel_format` | a GenICam name | `PixelFormat` (see [`super::genicam_pixels`]) |
//! | `size` | `WIDTHxHEIGHT` | `Width`, `Height` |
//! | `offset` | `XxY` | `OffsetX`, `OffsetY` (the region's corner) |
//! | `binning` | `N` or `HxV` | `BinningHorizontal`, `BinningVertical` |
//! | `acquisition` | `trigger` or `single_frame` | how each frame is asked for |
//! | `timeout_ms` | milliseconds, > 0 | how long a frame may take (default 2000), exposure added |

use super::genicam_pixels::{ACCEPTED_PIXEL_FORMATS, PixelFormat};

/// Which camera a `genicam:` URI names.
#[derive(Debug, Clone, PartialEq)]
pub enum GenicamCamera {
    /// The first camera Aravis finds.
    First,
    /// A device id as Aravis lists it, or a GigE camera's address.
    Id(String),
}

/// How each frame is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Acquisition {
    /// Acquisition runs from opening to closing with the trigger `FrameStart` on `Software`,
    /// and each capture fires `TriggerSoftware`: the frame is exposed after the request (after
    /// the arm stopped and the laser switched), and no `AcquisitionStart`/`AcquisitionStop`
    /// round trip is paid per frame. The default where the camera has `TriggerSoftware`.
    Trigger,
    /// `AcquisitionMode = SingleFrame`, and each capture starts the acquisition of one frame:
    /// for cameras without a software trigger (the default there), slower per frame.
    SingleFrame,
}

/// How long a frame may take by default, ms (the exposure is added).
pub const DEFAULT_FRAME_TIMEOUT_MS: u64 = 2000;

/// The keys accepted after `?`, for messages.
pub const GENICAM_KEYS: &str = "exposure_us, gain_db, pixel_format, size=WxH, offset=XxY, binning=N|HxV, \
     acquisition=trigger|single_frame, timeout_ms";

/// A parsed `genicam:` URI: the camera and the settings it asks for (`None`: leave the
/// camera's own).
#[derive(Debug, Clone, PartialEq)]
pub struct GenicamUri {
    pub camera: GenicamCamera,
    pub exposure_us: Option<f64>,
    pub gain_db: Option<f64>,
    /// Checked against the camera's own list on opening.
    pub pixel_format: Option<PixelFormat>,
    pub size_px: Option<(u32, u32)>,
    pub offset_px: Option<(u32, u32)>,
    pub binning: Option<(u32, u32)>,
    /// `None`: a trigger where the camera has one, else single frames.
    pub acquisition: Option<Acquisition>,
    pub timeout_ms: u64,
}

/// What follows `genicam:`, parsed; the error says which part is wrong and what is accepted.
pub fn parse_genicam_uri(rest: &str) -> Result<GenicamUri, String> {
    let (id, query) = match rest.split_once('?') {
        Some((id, query)) => (id, Some(query)),
        None => (rest, None),
    };
    let camera = match id {
        "" => {
            return Err(
                "genicam: needs a camera id as `geoloop cameras` lists it, or first \
                 (genicam:first)"
                    .into(),
            );
        }
        "first" => GenicamCamera::First,
        id => GenicamCamera::Id(id.to_owned()),
    };
    let mut uri = GenicamUri {
        camera,
        exposure_us: None,
        gain_db: None,
        pixel_format: None,
        size_px: None,
        offset_px: None,
        binning: None,
        acquisition: None,
        timeout_ms: DEFAULT_FRAME_TIMEOUT_MS,
    };
    for pair in query.into_iter().flat_map(|q| q.split('&')) {
        let Some((key, value)) = pair.split_once('=') else {
            return Err(format!(
                "option \"{pair}\" has no value (key=value); accepted keys: {GENICAM_KEYS}"
            ));
        };
        apply_option(&mut uri, key, value)?;
    }
    Ok(uri)
}

fn apply_option(uri: &mut GenicamUri, key: &str, value: &str) -> Result<(), String> {
    match key {
        "exposure_us" => {
            uri.exposure_us = Some(
                value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .ok_or_else(|| {
                        format!("exposure_us={value}: give the exposure in microseconds, > 0")
                    })?,
            );
        }
        "gain_db" => {
            uri.gain_db = Some(
                value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("gain_db={value}: give the gain in decibels"))?,
            );
        }
        "pixel_format" => {
            uri.pixel_format = Some(PixelFormat::from_name(value).ok_or_else(|| {
                format!("pixel_format={value}: geoloop converts {ACCEPTED_PIXEL_FORMATS}")
            })?);
        }
        "size" => uri.size_px = Some(pair_of(value, 1, "size", "WIDTHxHEIGHT, e.g. 1280x960")?),
        "offset" => uri.offset_px = Some(pair_of(value, 0, "offset", "XxY, e.g. 64x32")?),
        "binning" => {
            uri.binning = Some(match value.parse::<u32>() {
                Ok(n) if n > 0 => (n, n),
                _ => pair_of(value, 1, "binning", "N or HxV, e.g. 2 or 2x1")?,
            });
        }
        "acquisition" => {
            uri.acquisition = Some(match value {
                "trigger" => Acquisition::Trigger,
                "single_frame" => Acquisition::SingleFrame,
                _ => {
                    return Err(format!(
                        "acquisition={value}: accepted trigger or single_frame"
                    ));
                }
            });
        }
        "timeout_ms" => {
            uri.timeout_ms = value
                .parse::<u64>()
                .ok()
                .filter(|v| *v > 0)
                .ok_or_else(|| format!("timeout_ms={value}: give milliseconds, > 0"))?;
        }
        _ => {
            return Err(format!(
                "unknown option \"{key}={value}\"; accepted keys: {GENICAM_KEYS}"
            ));
        }
    }
    Ok(())
}

/// `AxB` as two integers of at least `min`.
fn pair_of(value: &str, min: u32, key: &str, form: &str) -> Result<(u32, u32), String> {
    value
        .split_once('x')
        .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)))
        .filter(|&(a, b)| a >= min && b >= min)
        .ok_or_else(|| format!("{key}={value}: give {form}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_read() {
        let uri = parse_genicam_uri(
            "Basler-21234567?exposure_us=2500&gain_db=3.5&pixel_format=BayerRG8&size=1280x960\
             &offset=16x8&binning=2&acquisition=single_frame&timeout_ms=500",
        )
        .unwrap();
        assert_eq!(uri.camera, GenicamCamera::Id("Basler-21234567".into()));
        assert_eq!(uri.exposure_us, Some(2500.0));
        assert_eq!(uri.gain_db, Some(3.5));
        assert_eq!(uri.pixel_format, Some(PixelFormat::BayerRg8));
        assert_eq!(uri.size_px, Some((1280, 960)));
        assert_eq!(uri.offset_px, Some((16, 8)));
        assert_eq!(uri.binning, Some((2, 2)));
        assert_eq!(uri.acquisition, Some(Acquisition::SingleFrame));
        assert_eq!(uri.timeout_ms, 500);
        let first = parse_genicam_uri("first").unwrap();
        assert_eq!(first.camera, GenicamCamera::First);
        assert_eq!(first.timeout_ms, DEFAULT_FRAME_TIMEOUT_MS);
        assert_eq!(first.acquisition, None);
        assert_eq!(
            parse_genicam_uri("x?binning=2x1").unwrap().binning,
            Some((2, 1))
        );
    }

    #[test]
    fn bad_values_name_the_key_and_the_accepted_form() {
        for (uri, expected) in [
            ("", "needs a camera id"),
            (
                "cam?exposure_us=-3",
                "exposure_us=-3: give the exposure in microseconds, > 0",
            ),
            ("cam?exposure_us=fast", "exposure_us=fast"),
            ("cam?gain_db=NaN", "gain_db=NaN: give the gain in decibels"),
            ("cam?size=1280", "size=1280: give WIDTHxHEIGHT"),
            ("cam?size=0x480", "size=0x480"),
            ("cam?binning=0", "binning=0: give N or HxV"),
            (
                "cam?acquisition=burst",
                "acquisition=burst: accepted trigger or single_frame",
            ),
            ("cam?timeout_ms=0", "timeout_ms=0: give milliseconds, > 0"),
            (
                "cam?fps=30",
                "unknown option \"fps=30\"; accepted keys: exposure_us",
            ),
            ("cam?exposure_us", "option \"exposure_us\" has no value"),
            (
                "cam?pixel_format=Mono12",
                "pixel_format=Mono12: geoloop converts Mono8, Mono16",
            ),
            ("cam?pixel_format=", "pixel_format=: geoloop converts"),
        ] {
            let error = parse_genicam_uri(uri).unwrap_err();
            assert!(error.contains(expected), "{uri}: {error}");
        }
    }
}
