//! A V4L2 camera ([`V4l2Source`], Linux only, built on every Linux) for [`super::FanucCell`]:
//! plain `libc` ioctls on `/dev/videoN`, no V4L2 crate.
//!
//! Opening: `VIDIOC_QUERYCAP` (a video capture device?), then `VIDIOC_S_FMT` asking for 8-bit
//! gray (`GREY`) at the requested size, falling back to `YUYV` (4:2:2, whose Y bytes are the
//! gray image); the driver may adjust the size, and the source reports what it got. Frames
//! come by mmap streaming (`VIDIOC_REQBUFS`, `QUERYBUF`, `QBUF`, `STREAMON`, `DQBUF`) where
//! the driver streams, else by `read()`. Every capture returns the newest frame as 8-bit gray,
//! pixels u right, v down.
//!
//! Exposure ([`CameraSource::set_exposure_scale`]): the control `exposure_time_absolute`
//! (`exposure_absolute` in older kernels' names; `V4L2_CID_EXPOSURE_ABSOLUTE`, 100 µs units),
//! with `auto_exposure` switched to manual while the exposure is scaled and put back, with the
//! exposure, when the scale returns to 1 (and when the source closes). A scaled exposure
//! outside the control's limits is refused with them named; a camera without the control
//! takes no exposure setting. [`list_v4l2_devices`] lists the capture nodes with their formats
//! (`geoloop cameras`).

use std::ffi::CString;
use std::path::{Path, PathBuf};

use image::GrayImage;

use super::fanuc::{CameraError, CameraSource};

mod listing;
pub use listing::{V4l2DeviceInfo, V4l2FormatInfo, list_v4l2_devices};

/// Four-character code of a pixel format, as V4L2 packs it.
pub const fn fourcc(code: &[u8; 4]) -> u32 {
    (code[0] as u32) | ((code[1] as u32) << 8) | ((code[2] as u32) << 16) | ((code[3] as u32) << 24)
}

/// 8-bit gray.
pub const PIX_GREY: u32 = fourcc(b"GREY");
/// YUV 4:2:2 packed Y0 U Y1 V.
pub const PIX_YUYV: u32 = fourcc(b"YUYV");

/// The pixel formats accepted, in order of preference.
pub const ACCEPTED_FORMATS: &str = "GREY (8-bit gray), YUYV (4:2:2)";

/// A pixel format code as text ("GREY", "MJPG").
pub fn fourcc_text(code: u32) -> String {
    code.to_le_bytes()
        .iter()
        .map(|&b| if b.is_ascii_graphic() { b as char } else { '?' })
        .collect()
}

/// A GREY frame (`bytes_per_line` >= width) as an image.
pub fn grey_to_gray(
    data: &[u8],
    width: u32,
    height: u32,
    bytes_per_line: u32,
) -> Option<GrayImage> {
    let (w, h, stride) = (width as usize, height as usize, bytes_per_line as usize);
    if stride < w || data.len() < stride * h.saturating_sub(1) + w {
        return None;
    }
    let mut out = Vec::with_capacity(w * h);
    for row in 0..h {
        out.extend_from_slice(&data[row * stride..row * stride + w]);
    }
    GrayImage::from_raw(width, height, out)
}

/// A YUYV frame (`bytes_per_line` >= 2 width) as an image: each pixel's Y (luma) byte.
pub fn yuyv_to_gray(
    data: &[u8],
    width: u32,
    height: u32,
    bytes_per_line: u32,
) -> Option<GrayImage> {
    let (w, h, stride) = (width as usize, height as usize, bytes_per_line as usize);
    if stride < 2 * w || data.len() < stride * h.saturating_sub(1) + 2 * w {
        return None;
    }
    let mut out = Vec::with_capacity(w * h);
    for row in 0..h {
        let line = &data[row * stride..row * stride + 2 * w];
        out.extend(line.iter().step_by(2));
    }
    GrayImage::from_raw(width, height, out)
}

// The kernel's structures (linux/videodev2.h), as laid out on the target.

#[repr(C)]
#[derive(Clone, Copy)]
struct Capability {
    driver: [u8; 16],
    card: [u8; 32],
    bus_info: [u8; 32],
    version: u32,
    capabilities: u32,
    device_caps: u32,
    reserved: [u32; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Default)]
struct PixFormat {
    width: u32,
    height: u32,
    pixelformat: u32,
    field: u32,
    bytesperline: u32,
    sizeimage: u32,
    colorspace: u32,
    private: u32,
    flags: u32,
    ycbcr_enc: u32,
    quantization: u32,
    xfer_func: u32,
}

/// `struct v4l2_format`: the union is 200 bytes and pointer-aligned (it holds a window with
/// pointers).
#[repr(C)]
#[derive(Clone, Copy)]
struct Format {
    kind: u32,
    fmt: FormatUnion,
}

#[repr(C)]
#[derive(Clone, Copy)]
union FormatUnion {
    pix: PixFormat,
    raw: [u8; 200],
    _align: [*const u8; 25],
}

#[repr(C)]
#[derive(Clone, Copy, Default)]
struct RequestBuffers {
    count: u32,
    kind: u32,
    memory: u32,
    capabilities: u32,
    flags: u8,
    reserved: [u8; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Buffer {
    index: u32,
    kind: u32,
    bytesused: u32,
    flags: u32,
    field: u32,
    timestamp: libc::timeval,
    timecode: [u32; 4],
    sequence: u32,
    memory: u32,
    m: BufferM,
    length: u32,
    reserved2: u32,
    request_fd: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
union BufferM {
    offset: u32,
    userptr: libc::c_ulong,
    fd: i32,
}

const BUF_TYPE_VIDEO_CAPTURE: u32 = 1;
const MEMORY_MMAP: u32 = 1;
const FIELD_NONE: u32 = 1;
const CAP_VIDEO_CAPTURE: u32 = 0x0000_0001;
const CAP_READWRITE: u32 = 0x0100_0000;
const CAP_STREAMING: u32 = 0x0400_0000;
const CAP_DEVICE_CAPS: u32 = 0x8000_0000;

/// Buffers asked for in mmap streaming.
const STREAM_BUFFERS: u32 = 4;

const fn ioc(dir: u32, nr: u32, size: usize) -> libc::c_ulong {
    ((dir << 30) | ((size as u32) << 16) | ((b'V' as u32) << 8) | nr) as libc::c_ulong
}
const READ: u32 = 2;
const WRITE: u32 = 1;
const VIDIOC_QUERYCAP: libc::c_ulong = ioc(READ, 0, std::mem::size_of::<Capability>());
const VIDIOC_S_FMT: libc::c_ulong = ioc(READ | WRITE, 5, std::mem::size_of::<Format>());
const VIDIOC_REQBUFS: libc::c_ulong = ioc(READ | WRITE, 8, std::mem::size_of::<RequestBuffers>());
const VIDIOC_QUERYBUF: libc::c_ulong = ioc(READ | WRITE, 9, std::mem::size_of::<Buffer>());
const VIDIOC_QBUF: libc::c_ulong = ioc(READ | WRITE, 15, std::mem::size_of::<Buffer>());
const VIDIOC_DQBUF: libc::c_ulong = ioc(READ | WRITE, 17, std::mem::size_of::<Buffer>());
const VIDIOC_STREAMON: libc::c_ulong = ioc(WRITE, 18, std::mem::size_of::<libc::c_int>());
const VIDIOC_STREAMOFF: libc::c_ulong = ioc(WRITE, 19, std::mem::size_of::<libc::c_int>());
const VIDIOC_G_CTRL: libc::c_ulong = ioc(READ | WRITE, 27, std::mem::size_of::<Control>());
const VIDIOC_S_CTRL: libc::c_ulong = ioc(READ | WRITE, 28, std::mem::size_of::<Control>());
const VIDIOC_QUERYCTRL: libc::c_ulong = ioc(READ | WRITE, 36, std::mem::size_of::<QueryCtrl>());

/// `V4L2_CID_EXPOSURE_AUTO` (`auto_exposure`), a menu: 1 is manual.
const CID_EXPOSURE_AUTO: u32 = 0x009a_0901;
/// `V4L2_CID_EXPOSURE_ABSOLUTE` (`exposure_time_absolute`), in 100 µs units.
const CID_EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
const EXPOSURE_MANUAL: i32 = 1;
const CTRL_FLAG_DISABLED: u32 = 0x0001;
/// The control's unit, µs.
const EXPOSURE_UNIT_US: f64 = 100.0;
/// The exposure control's name, for messages.
const EXPOSURE_CONTROL: &str = "exposure_time_absolute (exposure_absolute)";

/// `struct v4l2_queryctrl`.
#[repr(C)]
#[derive(Clone, Copy)]
struct QueryCtrl {
    id: u32,
    kind: u32,
    name: [u8; 32],
    minimum: i32,
    maximum: i32,
    step: i32,
    default_value: i32,
    flags: u32,
    reserved: [u32; 2],
}

/// `struct v4l2_control`.
#[repr(C)]
#[derive(Clone, Copy, Default)]
struct Control {
    id: u32,
    value: i32,
}

/// The exposure control's range, in its 100 µs units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExposureRange {
    pub min: i32,
    pub max: i32,
    pub step: i32,
}

/// The control value for `scale` times `base` (100 µs units), on the control's steps from
/// its minimum; a value outside the range is refused as the exposure asked for, µs.
pub fn scaled_exposure(base: i32, scale: f64, range: ExposureRange) -> Result<i32, f64> {
    let requested = f64::from(base) * scale;
    if !(requested.is_finite()
        && requested >= f64::from(range.min) - 0.5
        && requested <= f64::from(range.max) + 0.5)
    {
        return Err(requested * EXPOSURE_UNIT_US);
    }
    let step = f64::from(range.step.max(1));
    let steps = ((requested - f64::from(range.min)) / step).round();
    Ok(
        (f64::from(range.min) + steps * step).clamp(f64::from(range.min), f64::from(range.max))
            as i32,
    )
}

/// What a scaled exposure puts back.
#[derive(Debug, Clone, Copy)]
struct ScaledExposure {
    base: i32,
    auto_before: Option<i32>,
}

/// One mapped driver buffer.
struct Mapped {
    pointer: *mut libc::c_void,
    length: usize,
}

/// How frames arrive.
enum Io {
    Stream(Vec<Mapped>),
    Read(Vec<u8>),
}

/// A V4L2 video capture device as a [`CameraSource`].
pub struct V4l2Source {
    device: PathBuf,
    fd: libc::c_int,
    width: u32,
    height: u32,
    bytes_per_line: u32,
    pixel_format: u32,
    io: Io,
    exposure: Option<ExposureRange>,
    scaled: Option<ScaledExposure>,
}

impl std::fmt::Debug for V4l2Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Source")
            .field("device", &self.device)
            .field("size_px", &(self.width, self.height))
            .field("format", &fourcc_text(self.pixel_format))
            .finish_non_exhaustive()
    }
}

fn zeroed<T: Copy>() -> T {
    // SAFETY: used only for the plain-data kernel structures above, for which all-zero bytes
    // are a valid value (integers, byte arrays, a null pointer in a union).
    unsafe { std::mem::zeroed() }
}

/// `ioctl` retried on EINTR; the OS error otherwise.
fn xioctl<T>(fd: libc::c_int, request: libc::c_ulong, arg: &mut T) -> std::io::Result<()> {
    loop {
        // SAFETY: `arg` points to a live structure of the size `request` encodes.
        let rc = unsafe { libc::ioctl(fd, request as _, arg as *mut T) };
        if rc != -1 {
            return Ok(());
        }
        let error = std::io::Error::last_os_error();
        if error.kind() != std::io::ErrorKind::Interrupted {
            return Err(error);
        }
    }
}

impl V4l2Source {
    /// Opens `device` (e.g. `/dev/video0`) asking for `width` x `height` pixels (the driver
    /// may choose the nearest size it has; [`CameraSource::size_px`] tells).
    pub fn open(device: impl AsRef<Path>, width: u32, height: u32) -> Result<Self, CameraError> {
        let device = device.as_ref().to_path_buf();
        let name = device.display().to_string();
        let Ok(path) = CString::new(device.as_os_str().as_encoded_bytes()) else {
            return Err(CameraError::NoDevice {
                device: name,
                message: "the path holds a NUL byte".into(),
            });
        };
        // SAFETY: `path` is a NUL-terminated string that outlives the call.
        let fd = unsafe { libc::open(path.as_ptr(), libc::O_RDWR | libc::O_CLOEXEC) };
        if fd < 0 {
            return Err(CameraError::NoDevice {
                device: name,
                message: std::io::Error::last_os_error().to_string(),
            });
        }
        let mut source = V4l2Source {
            device,
            fd,
            width: 0,
            height: 0,
            bytes_per_line: 0,
            pixel_format: 0,
            io: Io::Read(Vec::new()),
            exposure: None,
            scaled: None,
        };
        // On error `source` drops here and closes the descriptor.
        source.configure(width, height)?;
        source.exposure = query_exposure(fd);
        Ok(source)
    }

    /// A control's value.
    fn control(&self, id: u32, what: &str) -> Result<i32, CameraError> {
        let mut control = Control { id, value: 0 };
        xioctl(self.fd, VIDIOC_G_CTRL, &mut control)
            .map_err(|e| self.device_error(&format!("VIDIOC_G_CTRL {what}"), e))?;
        Ok(control.value)
    }

    /// Set a control.
    fn set_control(&self, id: u32, value: i32, what: &str) -> Result<(), CameraError> {
        let mut control = Control { id, value };
        xioctl(self.fd, VIDIOC_S_CTRL, &mut control)
            .map_err(|e| self.device_error(&format!("VIDIOC_S_CTRL {what} = {value}"), e))
    }

    /// Auto exposure switched to manual where the driver has the control; what it was.
    fn switch_auto_exposure_off(&self) -> Result<Option<i32>, CameraError> {
        match self.control(CID_EXPOSURE_AUTO, "auto_exposure") {
            Ok(EXPOSURE_MANUAL) | Err(_) => Ok(None),
            Ok(mode) => {
                self.set_control(CID_EXPOSURE_AUTO, EXPOSURE_MANUAL, "auto_exposure")?;
                Ok(Some(mode))
            }
        }
    }

    fn name(&self) -> String {
        self.device.display().to_string()
    }

    fn device_error(&self, what: &str, error: std::io::Error) -> CameraError {
        CameraError::Device {
            device: self.name(),
            message: format!("{what}: {error}"),
        }
    }

    fn configure(&mut self, width: u32, height: u32) -> Result<(), CameraError> {
        let mut capability: Capability = zeroed();
        xioctl(self.fd, VIDIOC_QUERYCAP, &mut capability).map_err(|e| CameraError::NotCapture {
            device: self.name(),
            detail: format!("VIDIOC_QUERYCAP failed ({e}): not a V4L2 device"),
        })?;
        let caps = if capability.capabilities & CAP_DEVICE_CAPS != 0 {
            capability.device_caps
        } else {
            capability.capabilities
        };
        if caps & CAP_VIDEO_CAPTURE == 0 {
            return Err(CameraError::NotCapture {
                device: self.name(),
                detail: format!(
                    "capabilities {caps:#010x} lack VIDEO_CAPTURE: a video output, metadata or radio node; use the camera's capture node"
                ),
            });
        }
        if caps & (CAP_STREAMING | CAP_READWRITE) == 0 {
            return Err(CameraError::NotCapture {
                device: self.name(),
                detail: "the driver offers neither mmap streaming nor read()".into(),
            });
        }
        let mut got = None;
        for wanted in [PIX_GREY, PIX_YUYV] {
            let mut format: Format = zeroed();
            format.kind = BUF_TYPE_VIDEO_CAPTURE;
            format.fmt.pix = PixFormat {
                width,
                height,
                pixelformat: wanted,
                field: FIELD_NONE,
                ..PixFormat::default()
            };
            xioctl(self.fd, VIDIOC_S_FMT, &mut format)
                .map_err(|e| self.device_error("VIDIOC_S_FMT", e))?;
            // SAFETY: the driver filled the `pix` member for a capture buffer type.
            let pix = unsafe { format.fmt.pix };
            got = Some(pix);
            if pix.pixelformat == wanted {
                break;
            }
        }
        let Some(pix) = got.filter(|p| p.pixelformat == PIX_GREY || p.pixelformat == PIX_YUYV)
        else {
            return Err(CameraError::UnsupportedFormat {
                device: self.name(),
                format: got.map_or_else(|| "none".into(), |p| fourcc_text(p.pixelformat)),
                accepted: ACCEPTED_FORMATS.into(),
            });
        };
        let min_stride = if pix.pixelformat == PIX_GREY { 1 } else { 2 } * pix.width;
        self.width = pix.width;
        self.height = pix.height;
        self.bytes_per_line = pix.bytesperline.max(min_stride);
        self.pixel_format = pix.pixelformat;
        if caps & CAP_STREAMING != 0 {
            self.start_streaming()
        } else {
            let size =
                (pix.sizeimage as usize).max(self.bytes_per_line as usize * pix.height as usize);
            self.io = Io::Read(vec![0; size]);
            Ok(())
        }
    }

    fn start_streaming(&mut self) -> Result<(), CameraError> {
        let mut request = RequestBuffers {
            count: STREAM_BUFFERS,
            kind: BUF_TYPE_VIDEO_CAPTURE,
            memory: MEMORY_MMAP,
            ..RequestBuffers::default()
        };
        xioctl(self.fd, VIDIOC_REQBUFS, &mut request)
            .map_err(|e| self.device_error("VIDIOC_REQBUFS", e))?;
        if request.count == 0 {
            return Err(CameraError::Device {
                device: self.name(),
                message: "the driver granted no mmap buffers".into(),
            });
        }
        let mut mapped = Vec::new();
        for index in 0..request.count {
            let mut buffer = self.empty_buffer();
            buffer.index = index;
            xioctl(self.fd, VIDIOC_QUERYBUF, &mut buffer)
                .map_err(|e| self.device_error("VIDIOC_QUERYBUF", e))?;
            let length = buffer.length as usize;
            // SAFETY: maps the driver buffer the kernel just described (offset, length).
            let pointer = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    length,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED,
                    self.fd,
                    buffer.m.offset as libc::off_t,
                )
            };
            if pointer == libc::MAP_FAILED {
                let error = std::io::Error::last_os_error();
                self.io = Io::Stream(mapped);
                return Err(self.device_error("mmap", error));
            }
            mapped.push(Mapped { pointer, length });
            xioctl(self.fd, VIDIOC_QBUF, &mut buffer)
                .map_err(|e| self.device_error("VIDIOC_QBUF", e))?;
        }
        self.io = Io::Stream(mapped);
        let mut kind = BUF_TYPE_VIDEO_CAPTURE as libc::c_int;
        xioctl(self.fd, VIDIOC_STREAMON, &mut kind)
            .map_err(|e| self.device_error("VIDIOC_STREAMON", e))
    }

    fn empty_buffer(&self) -> Buffer {
        let mut buffer: Buffer = zeroed();
        buffer.kind = BUF_TYPE_VIDEO_CAPTURE;
        buffer.memory = MEMORY_MMAP;
        buffer
    }

    fn convert(&self, data: &[u8]) -> Result<GrayImage, CameraError> {
        let image = if self.pixel_format == PIX_GREY {
            grey_to_gray(data, self.width, self.height, self.bytes_per_line)
        } else {
            yuyv_to_gray(data, self.width, self.height, self.bytes_per_line)
        };
        image.ok_or_else(|| CameraError::Device {
            device: self.name(),
            message: format!(
                "a {} frame of {} bytes is short for {}x{} pixels at {} bytes per line",
                fourcc_text(self.pixel_format),
                data.len(),
                self.width,
                self.height,
                self.bytes_per_line
            ),
        })
    }
}

impl CameraSource for V4l2Source {
    fn capture(&mut self) -> Result<GrayImage, CameraError> {
        match &self.io {
            Io::Stream(mapped) => {
                let mut buffer = self.empty_buffer();
                xioctl(self.fd, VIDIOC_DQBUF, &mut buffer)
                    .map_err(|e| self.device_error("VIDIOC_DQBUF", e))?;
                let frame = mapped.get(buffer.index as usize).map(|m| {
                    let used = (buffer.bytesused as usize).min(m.length);
                    // SAFETY: the buffer is dequeued (the driver does not write it) and mapped
                    // for `m.length` bytes.
                    let data = unsafe { std::slice::from_raw_parts(m.pointer as *const u8, used) };
                    self.convert(data)
                });
                xioctl(self.fd, VIDIOC_QBUF, &mut buffer)
                    .map_err(|e| self.device_error("VIDIOC_QBUF", e))?;
                frame.unwrap_or_else(|| {
                    Err(CameraError::Device {
                        device: self.name(),
                        message: format!("the driver returned unknown buffer {}", buffer.index),
                    })
                })
            }
            Io::Read(scratch) => {
                let mut data = scratch.clone();
                // SAFETY: reads at most `data.len()` bytes into `data`.
                let n = unsafe { libc::read(self.fd, data.as_mut_ptr().cast(), data.len()) };
                if n < 0 {
                    return Err(self.device_error("read", std::io::Error::last_os_error()));
                }
                data.truncate(n as usize);
                self.convert(&data)
            }
        }
    }

    fn size_px(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn set_exposure_scale(&mut self, scale: f64) -> Result<bool, CameraError> {
        let Some(range) = self.exposure else {
            return Ok(false);
        };
        let scaled = match self.scaled {
            Some(scaled) => scaled,
            None if scale == 1.0 => return Ok(true),
            None => {
                // Manual first: with auto exposure on, the absolute value may be inactive.
                let auto_before = self.switch_auto_exposure_off()?;
                let base = self.control(CID_EXPOSURE_ABSOLUTE, EXPOSURE_CONTROL)?;
                ScaledExposure { base, auto_before }
            }
        };
        let value = match scaled_exposure(scaled.base, scale, range) {
            Ok(value) => value,
            Err(requested_us) => {
                if self.scaled.is_none()
                    && let Some(mode) = scaled.auto_before
                {
                    self.set_control(CID_EXPOSURE_AUTO, mode, "auto_exposure")?;
                }
                return Err(CameraError::ExposureOutOfRange {
                    camera: self.name(),
                    control: EXPOSURE_CONTROL.into(),
                    requested_us,
                    min_us: f64::from(range.min) * EXPOSURE_UNIT_US,
                    max_us: f64::from(range.max) * EXPOSURE_UNIT_US,
                });
            }
        };
        self.scaled = Some(scaled);
        let value = if scale == 1.0 { scaled.base } else { value };
        self.set_control(CID_EXPOSURE_ABSOLUTE, value, EXPOSURE_CONTROL)?;
        if scale == 1.0 {
            self.scaled = None;
            if let Some(mode) = scaled.auto_before {
                self.set_control(CID_EXPOSURE_AUTO, mode, "auto_exposure")?;
            }
        }
        Ok(true)
    }
}

/// The exposure control's range, where the driver has the control enabled.
fn query_exposure(fd: libc::c_int) -> Option<ExposureRange> {
    let mut query: QueryCtrl = zeroed();
    query.id = CID_EXPOSURE_ABSOLUTE;
    xioctl(fd, VIDIOC_QUERYCTRL, &mut query).ok()?;
    (query.flags & CTRL_FLAG_DISABLED == 0 && query.maximum >= query.minimum).then_some(
        ExposureRange {
            min: query.minimum,
            max: query.maximum,
            step: query.step,
        },
    )
}

impl Drop for V4l2Source {
    fn drop(&mut self) {
        if self.scaled.is_some() {
            // Best effort: put back the exposure and auto exposure found.
            let _ = self.set_exposure_scale(1.0);
        }
        if let Io::Stream(mapped) = &self.io {
            let mut kind = BUF_TYPE_VIDEO_CAPTURE as libc::c_int;
            let _ = xioctl(self.fd, VIDIOC_STREAMOFF, &mut kind);
            for m in mapped {
                // SAFETY: unmaps a region this source mapped, once.
                unsafe { libc::munmap(m.pointer, m.length) };
            }
        }
        // SAFETY: closes the descriptor this source opened, once.
        unsafe { libc::close(self.fd) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_structures_have_the_kernel_sizes() {
        // linux/videodev2.h on 64-bit Linux, and the ioctl numbers v4l2-ctl uses.
        assert_eq!(std::mem::size_of::<Capability>(), 104);
        assert_eq!(std::mem::size_of::<RequestBuffers>(), 20);
        if cfg!(target_pointer_width = "64") {
            assert_eq!(std::mem::size_of::<Format>(), 208);
            assert_eq!(std::mem::size_of::<Buffer>(), 88);
            assert_eq!(VIDIOC_QUERYCAP, 0x8068_5600);
            assert_eq!(VIDIOC_S_FMT, 0xc0d0_5605);
            assert_eq!(VIDIOC_DQBUF, 0xc058_5611);
        }
        assert_eq!(VIDIOC_STREAMON, 0x4004_5612);
        assert_eq!(std::mem::size_of::<QueryCtrl>(), 68);
        assert_eq!(VIDIOC_QUERYCTRL, 0xc044_5624);
        assert_eq!(VIDIOC_G_CTRL, 0xc008_561b);
        assert_eq!(VIDIOC_S_CTRL, 0xc008_561c);
        assert_eq!(fourcc_text(PIX_YUYV), "YUYV");
        assert_eq!(PIX_GREY, 0x5945_5247);
    }

    #[test]
    fn grey_frames_drop_the_line_padding() {
        // 3x2 pixels, 4 bytes per line (one byte of padding, 0xee).
        let data = [1, 2, 3, 0xee, 4, 5, 6];
        let image = grey_to_gray(&data, 3, 2, 4).unwrap();
        assert_eq!(image.as_raw(), &vec![1, 2, 3, 4, 5, 6]);
        assert!(grey_to_gray(&data[..6], 3, 2, 4).is_none());
        assert!(grey_to_gray(&data, 3, 2, 2).is_none());
    }

    #[test]
    fn yuyv_frames_keep_the_luma_bytes() {
        // 2x2 pixels: Y0 U Y1 V per pixel pair, 6 bytes per line (2 of padding).
        let data = [10, 128, 20, 129, 0, 0, 30, 127, 40, 126];
        let image = yuyv_to_gray(&data, 2, 2, 6).unwrap();
        assert_eq!(image.as_raw(), &vec![10, 20, 30, 40]);
        assert!(yuyv_to_gray(&data[..9], 2, 2, 6).is_none());
    }

    #[test]
    fn exposures_are_scaled_onto_the_control_s_steps_within_its_range() {
        // A UVC webcam's exposure_time_absolute: 3 to 2047 (0.3 to 204.7 ms), step 1.
        let uvc = ExposureRange {
            min: 3,
            max: 2047,
            step: 1,
        };
        assert_eq!(scaled_exposure(156, 0.6, uvc), Ok(94)); // 93.6 -> 94
        assert_eq!(scaled_exposure(156, 1.0, uvc), Ok(156));
        assert_eq!(scaled_exposure(1000, 2.0, uvc), Ok(2000));
        // Beyond the range: the exposure asked for, µs.
        assert_eq!(scaled_exposure(1000, 4.0, uvc), Err(400_000.0));
        assert_eq!(scaled_exposure(4, 0.5, uvc), Err(200.0));
        // Steps of 10 from 5: 5, 15, 25, ...
        let coarse = ExposureRange {
            min: 5,
            max: 505,
            step: 10,
        };
        assert_eq!(scaled_exposure(105, 0.6, coarse), Ok(65)); // 63 -> 65
        assert_eq!(scaled_exposure(105, 1.3, coarse), Ok(135)); // 136.5 -> 135
    }

    #[test]
    fn a_missing_device_is_named() {
        let error = V4l2Source::open("/dev/video-geoloop-missing", 640, 480).unwrap_err();
        assert_eq!(
            error.to_string(),
            "no camera device /dev/video-geoloop-missing: No such file or directory (os error 2); give a V4L2 capture node such as /dev/video0"
        );
    }

    #[test]
    fn a_file_that_is_not_a_video_device_is_refused() {
        let error = V4l2Source::open("/dev/null", 640, 480).unwrap_err();
        let text = error.to_string();
        assert!(
            text.starts_with("/dev/null is not a V4L2 capture device: VIDIOC_QUERYCAP failed (")
                && text.ends_with("): not a V4L2 device"),
            "{text}"
        );
    }
}
