//! The V4L2 capture nodes under `/dev` with their formats and discrete frame sizes, for
//! `geoloop cameras`: `VIDIOC_QUERYCAP`, `VIDIOC_ENUM_FMT` and `VIDIOC_ENUM_FRAMESIZES` on each
//! `/dev/video*` node, opened without touching its format or streaming.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use super::{
    BUF_TYPE_VIDEO_CAPTURE, CAP_DEVICE_CAPS, CAP_VIDEO_CAPTURE, Capability, PIX_GREY, PIX_YUYV,
    READ, VIDIOC_QUERYCAP, WRITE, fourcc_text, ioc, xioctl, zeroed,
};

const VIDIOC_ENUM_FMT: libc::c_ulong = ioc(READ | WRITE, 2, std::mem::size_of::<FmtDesc>());
const VIDIOC_ENUM_FRAMESIZES: libc::c_ulong =
    ioc(READ | WRITE, 74, std::mem::size_of::<FrmSizeEnum>());

/// `struct v4l2_fmtdesc`.
#[repr(C)]
#[derive(Clone, Copy)]
struct FmtDesc {
    index: u32,
    kind: u32,
    flags: u32,
    description: [u8; 32],
    pixelformat: u32,
    mbus_code: u32,
    reserved: [u32; 3],
}

/// `struct v4l2_frmsizeenum`: a discrete size, or the stepwise range's six numbers.
#[repr(C)]
#[derive(Clone, Copy)]
struct FrmSizeEnum {
    index: u32,
    pixel_format: u32,
    kind: u32,
    sizes: [u32; 6],
    reserved: [u32; 2],
}

const FRMSIZE_TYPE_DISCRETE: u32 = 1;

/// A V4L2 capture node as `geoloop cameras` lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct V4l2DeviceInfo {
    pub device: PathBuf,
    /// The camera's name (`card`), driver and bus, as the driver gives them.
    pub card: String,
    pub driver: String,
    pub bus: String,
    pub formats: Vec<V4l2FormatInfo>,
}

/// A pixel format a V4L2 node offers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct V4l2FormatInfo {
    /// The four-character code ("YUYV").
    pub fourcc: String,
    pub description: String,
    /// Discrete frame sizes (width, height), or empty where the driver gives a range.
    pub sizes_px: Vec<(u32, u32)>,
    /// Whether [`super::V4l2Source`] converts it to gray (GREY, YUYV).
    pub converted: bool,
}

/// Text of a NUL-padded kernel string.
fn kernel_text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// The V4L2 video capture nodes under `/dev` (`video*`, in name order) with their formats;
/// nodes that cannot be opened or do not capture video (metadata nodes) are left out.
pub fn list_v4l2_devices() -> Vec<V4l2DeviceInfo> {
    let Ok(listing) = std::fs::read_dir("/dev") else {
        return Vec::new();
    };
    let mut nodes: Vec<PathBuf> = listing
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| {
            path.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("video"))
        })
        .collect();
    nodes.sort();
    nodes
        .iter()
        .filter_map(|node| describe_node(node))
        .collect()
}

/// One node's capabilities and formats, where it is a capture node.
fn describe_node(node: &Path) -> Option<V4l2DeviceInfo> {
    let path = CString::new(node.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: `path` is a NUL-terminated string that outlives the call.
    let fd = unsafe {
        libc::open(
            path.as_ptr(),
            libc::O_RDWR | libc::O_NONBLOCK | libc::O_CLOEXEC,
        )
    };
    if fd < 0 {
        return None;
    }
    let mut capability: Capability = zeroed();
    let info = xioctl(fd, VIDIOC_QUERYCAP, &mut capability)
        .ok()
        .filter(|_| {
            let caps = if capability.capabilities & CAP_DEVICE_CAPS != 0 {
                capability.device_caps
            } else {
                capability.capabilities
            };
            caps & CAP_VIDEO_CAPTURE != 0
        })
        .map(|_| V4l2DeviceInfo {
            device: node.to_path_buf(),
            card: kernel_text(&capability.card),
            driver: kernel_text(&capability.driver),
            bus: kernel_text(&capability.bus_info),
            formats: list_formats(fd),
        });
    // SAFETY: closes the descriptor opened above, once.
    unsafe { libc::close(fd) };
    info
}

/// The capture formats of an open node, each with its discrete sizes.
fn list_formats(fd: libc::c_int) -> Vec<V4l2FormatInfo> {
    let mut formats = Vec::new();
    for index in 0.. {
        let mut desc: FmtDesc = zeroed();
        desc.index = index;
        desc.kind = BUF_TYPE_VIDEO_CAPTURE;
        if xioctl(fd, VIDIOC_ENUM_FMT, &mut desc).is_err() {
            break;
        }
        let mut sizes_px = Vec::new();
        for size_index in 0.. {
            let mut size: FrmSizeEnum = zeroed();
            size.index = size_index;
            size.pixel_format = desc.pixelformat;
            if xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &mut size).is_err()
                || size.kind != FRMSIZE_TYPE_DISCRETE
            {
                break;
            }
            sizes_px.push((size.sizes[0], size.sizes[1]));
        }
        formats.push(V4l2FormatInfo {
            fourcc: fourcc_text(desc.pixelformat),
            description: kernel_text(&desc.description),
            sizes_px,
            converted: desc.pixelformat == PIX_GREY || desc.pixelformat == PIX_YUYV,
        });
    }
    formats
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_structures_have_the_kernel_sizes() {
        // linux/videodev2.h, and the ioctl numbers v4l2-ctl uses.
        assert_eq!(std::mem::size_of::<FmtDesc>(), 64);
        assert_eq!(std::mem::size_of::<FrmSizeEnum>(), 44);
        assert_eq!(VIDIOC_ENUM_FMT, 0xc040_5602);
        assert_eq!(VIDIOC_ENUM_FRAMESIZES, 0xc02c_564a);
    }

    #[test]
    fn kernel_strings_end_at_the_first_nul() {
        assert_eq!(kernel_text(b"uvcvideo\0\0\0junk"), "uvcvideo");
        assert_eq!(kernel_text(b"full"), "full");
    }

    #[test]
    fn nodes_that_are_not_video_devices_are_left_out() {
        assert_eq!(describe_node(Path::new("/dev/null")), None);
        assert_eq!(describe_node(Path::new("/dev/video-geoloop-missing")), None);
    }
}
