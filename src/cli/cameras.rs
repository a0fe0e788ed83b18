//! `geoloop cameras [--grab URI --out FILE.png]`: the cameras this computer can see, for a
//! cell's first day. GenICam cameras (GigE Vision, USB3 Vision, through Aravis: cargo feature
//! `genicam`) with their vendor, model, serial number, protocol, address and the `genicam:` URI
//! that names them; V4L2 capture nodes (Linux) with their pixel formats and discrete frame
//! sizes, those geoloop converts marked. `--grab` takes one frame from any camera URI (the
//! forms `geoloop run --camera` takes) and writes it as an 8-bit gray PNG: what the maneuver
//! would get.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::cell::camera_uri::open_camera_as_is;

/// Arguments of `geoloop cameras`.
#[derive(Debug, Clone, clap::Args)]
pub struct CamerasArgs {
    /// Take one frame from this camera URI (genicam:ID, v4l2:/dev/videoN, http://..., folder:DIR)
    /// instead of listing.
    #[arg(long, value_name = "URI", requires = "out")]
    pub grab: Option<String>,
    /// Where the grabbed frame is written (PNG).
    #[arg(long, value_name = "FILE.png", requires = "grab")]
    pub out: Option<PathBuf>,
}

/// List the cameras, or grab one frame.
pub fn run(args: &CamerasArgs) -> anyhow::Result<()> {
    match (&args.grab, &args.out) {
        (Some(uri), Some(out)) => grab(uri, out),
        _ => {
            print!("{}", listing());
            Ok(())
        }
    }
}

/// One frame from `uri`, written to `out`.
fn grab(uri: &str, out: &Path) -> anyhow::Result<()> {
    if !out
        .extension()
        .is_some_and(|ext| ext.eq_ignore_ascii_case("png"))
    {
        anyhow::bail!("--out {}: give a .png file", out.display());
    }
    let mut source = open_camera_as_is(uri)?;
    let frame = source
        .capture()
        .with_context(|| format!("camera URI \"{uri}\": capture"))?;
    frame
        .save(out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    let (width, height) = frame.dimensions();
    println!(
        "{uri}: one {width}x{height} frame written to {}",
        out.display()
    );
    Ok(())
}

/// Every camera source's cameras, as text.
fn listing() -> String {
    let mut text = String::new();
    genicam_listing(&mut text);
    v4l2_listing(&mut text);
    text
}

#[cfg(feature = "genicam")]
fn genicam_listing(text: &mut String) {
    let cameras = crate::cell::list_genicam_cameras();
    let _ = writeln!(text, "GenICam cameras (Aravis): {}", cameras.len());
    for camera in cameras {
        let _ = writeln!(
            text,
            "  genicam:{}  vendor {}, model {}, serial {}, {} at {}",
            camera.id, camera.vendor, camera.model, camera.serial, camera.protocol, camera.address
        );
    }
}

#[cfg(not(feature = "genicam"))]
fn genicam_listing(text: &mut String) {
    let _ = writeln!(
        text,
        "GenICam cameras: not built (cargo feature genicam, which needs Aravis: apt-get install \
         libaravis-dev libusb-1.0-0-dev pkg-config)"
    );
}

#[cfg(target_os = "linux")]
fn v4l2_listing(text: &mut String) {
    let devices = crate::cell::v4l2::list_v4l2_devices();
    let _ = writeln!(text, "V4L2 cameras: {}", devices.len());
    for device in devices {
        let _ = writeln!(
            text,
            "  v4l2:{}  {} ({}, {})",
            device.device.display(),
            device.card,
            device.driver,
            device.bus
        );
        for format in device.formats {
            let sizes: Vec<String> = format
                .sizes_px
                .iter()
                .map(|(w, h)| format!("{w}x{h}"))
                .collect();
            let _ = writeln!(
                text,
                "    {} ({}){}: {}",
                format.fourcc,
                format.description,
                if format.converted {
                    ""
                } else {
                    ", not converted"
                },
                if sizes.is_empty() {
                    "sizes in a range".to_owned()
                } else {
                    sizes.join(" ")
                }
            );
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn v4l2_listing(text: &mut String) {
    let _ = writeln!(text, "V4L2 cameras: Linux only");
}
