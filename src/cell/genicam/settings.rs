//! Setting a GenICam camera up as its `genicam:` URI asks, when it opens: pixel format, binning
//! and region, gain, exposure, acquisition. Each refusal names the URI's key and what the
//! camera accepts (its list, its limits, what it made of the request).

use aravis::prelude::*;
use aravis::{Auto, Camera, glib};

use super::super::fanuc::CameraError;
use super::super::genicam_pixels::{ACCEPTED_PIXEL_FORMATS, PixelFormat};
use super::super::genicam_uri::{Acquisition, GenicamUri};
use super::{classify, setting};

/// The exposure feature a camera has and its limits, µs.
#[derive(Debug, Clone)]
pub(super) struct ExposureControl {
    pub(super) feature: &'static str,
    pub(super) min_us: f64,
    pub(super) max_us: f64,
}

/// The pixel format the URI asks for (checked against the camera's own list), or else the
/// camera's own where geoloop converts it, or else the first of the camera's that it converts.
pub(super) fn select_pixel_format(
    camera: &Camera,
    name: &str,
    requested: Option<PixelFormat>,
) -> Result<PixelFormat, CameraError> {
    let offered: Vec<String> = camera
        .dup_available_pixel_formats_as_strings()
        .map_err(|e| classify(name, "pixel format list", &e))?
        .iter()
        .map(|s| s.to_string())
        .collect();
    let converted: Vec<PixelFormat> = offered
        .iter()
        .filter_map(|s| PixelFormat::from_name(s))
        .collect();
    let current = camera
        .pixel_format()
        .ok()
        .and_then(|f| PixelFormat::from_pfnc(f.raw()));
    let chosen = match requested {
        Some(format) if converted.contains(&format) => format,
        Some(format) => {
            return Err(setting(
                name,
                "pixel_format",
                format!(
                    "{} is not one the camera offers ({}); of those geoloop converts: {}",
                    format.name(),
                    offered.join(", "),
                    names(&converted)
                ),
            ));
        }
        None => match current {
            Some(format) => format,
            None => PixelFormat::ALL
                .into_iter()
                .find(|f| converted.contains(f))
                .ok_or_else(|| {
                    setting(
                        name,
                        "pixel_format",
                        format!(
                            "the camera offers {}, none of which geoloop converts \
                             ({ACCEPTED_PIXEL_FORMATS})",
                            offered.join(", ")
                        ),
                    )
                })?,
        },
    };
    if current != Some(chosen) {
        camera
            .set_pixel_format(aravis::PixelFormat::from_raw(chosen.pfnc()))
            .map_err(|e| setting(name, "pixel_format", e.message().to_owned()))?;
    }
    Ok(chosen)
}

fn names(formats: &[PixelFormat]) -> String {
    if formats.is_empty() {
        return "none".into();
    }
    formats
        .iter()
        .map(|f| f.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Binning, then the region (size and offset), each read back: a camera that rounds or clamps
/// a request is refused with what it made of it and its limits.
pub(super) fn set_region(camera: &Camera, name: &str, uri: &GenicamUri) -> Result<(), CameraError> {
    if let Some((horizontal, vertical)) = uri.binning {
        let bounds = camera.x_binning_bounds().ok();
        camera
            .set_binning(horizontal as i32, vertical as i32)
            .map_err(|e| setting(name, "binning", e.message().to_owned()))?;
        let got = camera
            .binning()
            .map_err(|e| classify(name, "binning read", &e))?;
        if got != (horizontal as i32, vertical as i32) {
            return Err(setting(
                name,
                "binning",
                format!(
                    "asked {horizontal}x{vertical}, the camera set {}x{} (horizontal binning \
                     {})",
                    got.0,
                    got.1,
                    bounds.map_or("unknown".into(), |(lo, hi)| format!("{lo} to {hi}"))
                ),
            ));
        }
    }
    if uri.size_px.is_none() && uri.offset_px.is_none() {
        return Ok(());
    }
    let (x0, y0, w0, h0) = camera
        .region()
        .map_err(|e| classify(name, "region read", &e))?;
    let (x, y) = uri
        .offset_px
        .map_or((x0, y0), |(x, y)| (x as i32, y as i32));
    let (w, h) = uri.size_px.map_or((w0, h0), |(w, h)| (w as i32, h as i32));
    // Within the limits the camera gives (not every camera checks them itself).
    for (key, what, value, bounds) in [
        ("size", "width", w, camera.width_bounds()),
        ("size", "height", h, camera.height_bounds()),
        ("offset", "x", x, camera.x_offset_bounds()),
        ("offset", "y", y, camera.y_offset_bounds()),
    ] {
        if let Ok((lo, hi)) = bounds
            && !(lo..=hi).contains(&value)
        {
            return Err(setting(
                name,
                key,
                format!("{what} {value} is outside the camera's limits, {lo} to {hi}"),
            ));
        }
    }
    // Errors here are read back below as what the camera kept.
    let _ = camera.set_region(x, y, w, h);
    let got = camera
        .region()
        .map_err(|e| classify(name, "region read", &e))?;
    if got != (x, y, w, h) {
        let bounds = |b: Result<(i32, i32), glib::Error>| {
            b.map_or("unknown".into(), |(lo, hi)| format!("{lo} to {hi}"))
        };
        return Err(setting(
            name,
            if uri.size_px.is_some() {
                "size"
            } else {
                "offset"
            },
            format!(
                "asked {w}x{h} at {x}x{y}, the camera set {}x{} at {}x{} (width {}, height {})",
                got.2,
                got.3,
                got.0,
                got.1,
                bounds(camera.width_bounds()),
                bounds(camera.height_bounds())
            ),
        ));
    }
    Ok(())
}

/// `Gain` (dB, as the SFNC defines it) within the camera's limits, auto gain off.
pub(super) fn set_gain(camera: &Camera, name: &str, gain_db: f64) -> Result<(), CameraError> {
    if !camera.is_feature_available("Gain").unwrap_or(false) {
        let raw = if camera.is_feature_available("GainRaw").unwrap_or(false) {
            " (it has GainRaw, in device units: set it with `arv-tool-0.8 control GainRaw=N`)"
        } else {
            ""
        };
        return Err(setting(
            name,
            "gain_db",
            format!("the camera has no Gain feature in dB{raw}"),
        ));
    }
    let (min_db, max_db) = camera
        .float_bounds("Gain")
        .map_err(|e| classify(name, "gain limits read", &e))?;
    if !(min_db..=max_db).contains(&gain_db) {
        return Err(setting(
            name,
            "gain_db",
            format!("{gain_db} dB is outside the camera's Gain limits, {min_db} to {max_db} dB"),
        ));
    }
    if camera.is_gain_auto_available().unwrap_or(false) {
        camera
            .set_gain_auto(Auto::Off)
            .map_err(|e| setting(name, "gain_db", format!("auto gain off: {}", e.message())))?;
    }
    camera
        .set_float("Gain", gain_db)
        .map_err(|e| setting(name, "gain_db", e.message().to_owned()))
}

/// `ExposureTime` where the camera has it, else `ExposureTimeAbs`, with its limits.
pub(super) fn exposure_control(camera: &Camera) -> Option<ExposureControl> {
    ["ExposureTime", "ExposureTimeAbs"]
        .into_iter()
        .find(|f| camera.is_feature_available(f).unwrap_or(false))
        .and_then(|feature| {
            let (min_us, max_us) = camera.float_bounds(feature).ok()?;
            Some(ExposureControl {
                feature,
                min_us,
                max_us,
            })
        })
}

/// The URI's exposure, within the limits, auto exposure off.
pub(super) fn set_base_exposure(
    camera: &Camera,
    name: &str,
    control: &ExposureControl,
    exposure_us: f64,
) -> Result<(), CameraError> {
    if !(control.min_us..=control.max_us).contains(&exposure_us) {
        return Err(CameraError::ExposureOutOfRange {
            camera: name.to_owned(),
            control: control.feature.into(),
            requested_us: exposure_us,
            min_us: control.min_us,
            max_us: control.max_us,
        });
    }
    if camera.is_exposure_auto_available().unwrap_or(false) {
        camera.set_exposure_time_auto(Auto::Off).map_err(|e| {
            setting(
                name,
                "exposure_us",
                format!("auto exposure off: {}", e.message()),
            )
        })?;
    }
    camera
        .set_float(control.feature, exposure_us)
        .map_err(|e| setting(name, "exposure_us", e.message().to_owned()))
}

/// The acquisition asked for, or the software trigger where the camera has one, set up.
pub(super) fn set_acquisition(
    camera: &Camera,
    name: &str,
    requested: Option<Acquisition>,
) -> Result<Acquisition, CameraError> {
    let triggerable = camera.is_software_trigger_supported().is_ok();
    let acquisition = match requested {
        Some(Acquisition::Trigger) if !triggerable => {
            return Err(setting(
                name,
                "acquisition",
                "the camera has no software trigger (TriggerSoftware): use \
                 acquisition=single_frame"
                    .into(),
            ));
        }
        Some(acquisition) => acquisition,
        None if triggerable => Acquisition::Trigger,
        None => Acquisition::SingleFrame,
    };
    let step = |e: glib::Error| setting(name, "acquisition", e.message().to_owned());
    match acquisition {
        Acquisition::Trigger => {
            camera
                .set_acquisition_mode(aravis::AcquisitionMode::Continuous)
                .map_err(step)?;
            camera.set_trigger("Software").map_err(step)?;
        }
        Acquisition::SingleFrame => {
            // A trigger left on would hold every frame back.
            if triggerable {
                camera.clear_triggers().map_err(step)?;
            }
            camera
                .set_acquisition_mode(aravis::AcquisitionMode::SingleFrame)
                .map_err(step)?;
        }
    }
    Ok(acquisition)
}
