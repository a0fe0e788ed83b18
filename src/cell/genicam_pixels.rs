//! The pixel formats of GenICam cameras that geoloop turns into its 8-bit gray frames, by their
//! GenICam names (the Standard Features Naming Convention) and their Pixel Format Naming
//! Convention codes (what a GigE Vision or USB3 Vision stream carries).
//!
//! - `Mono8`: as is; `Mono16`: the high byte (little-endian words, as PFNC lays them out).
//! - `RGB8`, `BGR8`: the luma of ITU-R BT.601, (77 R + 150 G + 29 B + 128) / 256, the weights
//!   machine-vision libraries use.
//! - `BayerRG8`, `BayerGR8`, `BayerGB8`, `BayerBG8` (named by the two colours of the first row):
//!   bilinear demosaicking (each missing colour the mean of its two or four nearest samples,
//!   the edges mirrored so that every neighbour keeps its colour), then the same luma. A gray
//!   pixel sits where the sensor's pixel sits: no half-pixel shift, so spot and marker
//!   centroids are where a Mono8 camera would put them.
//!
//! Packed formats (`Mono10p`, `Mono12Packed`, ...) and YUV are not converted: the source
//! refuses them by name when it opens.

use image::GrayImage;

/// A pixel format geoloop converts to gray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    Mono8,
    Mono16,
    BayerRg8,
    BayerGr8,
    BayerGb8,
    BayerBg8,
    Rgb8,
    Bgr8,
}

/// The formats converted, by their GenICam names, for messages.
pub const ACCEPTED_PIXEL_FORMATS: &str =
    "Mono8, Mono16, BayerRG8, BayerGR8, BayerGB8, BayerBG8, RGB8, BGR8";

impl PixelFormat {
    /// Every format converted, Mono8 (the cheapest, and exact) first: the order in which a
    /// source picks one when the camera's own is not converted and the URI names none.
    pub const ALL: [PixelFormat; 8] = [
        PixelFormat::Mono8,
        PixelFormat::Mono16,
        PixelFormat::BayerRg8,
        PixelFormat::BayerGr8,
        PixelFormat::BayerGb8,
        PixelFormat::BayerBg8,
        PixelFormat::Rgb8,
        PixelFormat::Bgr8,
    ];

    /// The GenICam (SFNC) name, as `PixelFormat` lists it.
    pub fn name(self) -> &'static str {
        match self {
            PixelFormat::Mono8 => "Mono8",
            PixelFormat::Mono16 => "Mono16",
            PixelFormat::BayerRg8 => "BayerRG8",
            PixelFormat::BayerGr8 => "BayerGR8",
            PixelFormat::BayerGb8 => "BayerGB8",
            PixelFormat::BayerBg8 => "BayerBG8",
            PixelFormat::Rgb8 => "RGB8",
            PixelFormat::Bgr8 => "BGR8",
        }
    }

    /// A format from its GenICam name; the older names `RGB8Packed` and `BGR8Packed` (GigE
    /// Vision 1.x cameras) name the same layouts.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "RGB8Packed" => Some(PixelFormat::Rgb8),
            "BGR8Packed" => Some(PixelFormat::Bgr8),
            _ => Self::ALL.into_iter().find(|f| f.name() == name),
        }
    }

    /// The PFNC code a stream's buffers carry.
    pub fn pfnc(self) -> u32 {
        match self {
            PixelFormat::Mono8 => 0x0108_0001,
            PixelFormat::Mono16 => 0x0110_0007,
            PixelFormat::BayerGr8 => 0x0108_0008,
            PixelFormat::BayerRg8 => 0x0108_0009,
            PixelFormat::BayerGb8 => 0x0108_000a,
            PixelFormat::BayerBg8 => 0x0108_000b,
            PixelFormat::Rgb8 => 0x0218_0014,
            PixelFormat::Bgr8 => 0x0218_0015,
        }
    }

    /// The format a PFNC code names, where geoloop converts it.
    pub fn from_pfnc(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.pfnc() == code)
    }

    /// Bytes per pixel in a frame's lines.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Mono16 => 2,
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => 3,
            _ => 1,
        }
    }

    /// Where red sits in the 2x2 colour tile of a Bayer format (x, y), blue in the opposite
    /// corner.
    fn red_in_tile(self) -> Option<(usize, usize)> {
        match self {
            PixelFormat::BayerRg8 => Some((0, 0)),
            PixelFormat::BayerGr8 => Some((1, 0)),
            PixelFormat::BayerGb8 => Some((0, 1)),
            PixelFormat::BayerBg8 => Some((1, 1)),
            _ => None,
        }
    }
}

/// A frame of `format`, `width` x `height` pixels, `bytes_per_line` bytes from one line's start
/// to the next (at least `width` times the pixel's bytes), as 8-bit gray; `None` when `data`
/// is too short for it (or a Bayer frame narrower or lower than its 2x2 tile).
pub fn to_gray(
    format: PixelFormat,
    data: &[u8],
    width: u32,
    height: u32,
    bytes_per_line: usize,
) -> Option<GrayImage> {
    let (w, h) = (width as usize, height as usize);
    let line_bytes = w.checked_mul(format.bytes_per_pixel())?;
    let needed = bytes_per_line
        .checked_mul(h.saturating_sub(1))?
        .checked_add(line_bytes)?;
    if bytes_per_line < line_bytes || data.len() < needed {
        return None;
    }
    let line = |y: usize| &data[y * bytes_per_line..y * bytes_per_line + line_bytes];
    let mut gray = Vec::with_capacity(w * h);
    match format {
        PixelFormat::Mono8 => (0..h).for_each(|y| gray.extend_from_slice(line(y))),
        PixelFormat::Mono16 => {
            (0..h).for_each(|y| gray.extend(line(y).chunks_exact(2).map(|p| p[1])));
        }
        PixelFormat::Rgb8 | PixelFormat::Bgr8 => {
            let rgb = format == PixelFormat::Rgb8;
            for y in 0..h {
                gray.extend(line(y).chunks_exact(3).map(|p| {
                    let (r, b) = if rgb { (p[0], p[2]) } else { (p[2], p[0]) };
                    luma(u32::from(r), u32::from(p[1]), u32::from(b), 1)
                }));
            }
        }
        _ => return bayer_to_gray(format, data, w, h, bytes_per_line),
    }
    GrayImage::from_raw(width, height, gray)
}

/// BT.601 luma of colour values each given `times` times over (1, 2 or 4: sums of samples).
fn luma(red: u32, green: u32, blue: u32, times: u32) -> u8 {
    let scaled = 77 * red + 150 * green + 29 * blue;
    let divisor = 256 * times;
    ((scaled + divisor / 2) / divisor).min(255) as u8
}

/// Bilinear demosaicking of an 8-bit Bayer frame (the module's doc), then luma.
fn bayer_to_gray(
    format: PixelFormat,
    data: &[u8],
    w: usize,
    h: usize,
    bytes_per_line: usize,
) -> Option<GrayImage> {
    let (red_x, red_y) = format.red_in_tile()?;
    if w < 2 || h < 2 {
        return None;
    }
    // Mirrored about the edge pixel: -1 -> 1 and w -> w - 2 keep the colour of the tile.
    let mirror = |i: isize, n: usize| -> usize {
        if i < 0 {
            i.unsigned_abs()
        } else if i as usize >= n {
            2 * (n - 1) - i as usize
        } else {
            i as usize
        }
    };
    let at = |x: usize, y: usize, dx: isize, dy: isize| -> u32 {
        let xx = mirror(x as isize + dx, w);
        let yy = mirror(y as isize + dy, h);
        u32::from(data[yy * bytes_per_line + xx])
    };
    let mut gray = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let here = at(x, y, 0, 0);
            let cross = at(x, y, -1, 0) + at(x, y, 1, 0) + at(x, y, 0, -1) + at(x, y, 0, 1);
            let diagonal = at(x, y, -1, -1) + at(x, y, 1, -1) + at(x, y, -1, 1) + at(x, y, 1, 1);
            let across = at(x, y, -1, 0) + at(x, y, 1, 0);
            let vertical = at(x, y, 0, -1) + at(x, y, 0, 1);
            let (on_red_column, on_red_row) = (x % 2 == red_x, y % 2 == red_y);
            // Each colour as a sum of four samples' worth.
            let (red, green, blue) = match (on_red_column, on_red_row) {
                (true, true) => (4 * here, cross, diagonal),
                (false, false) => (diagonal, cross, 4 * here),
                // Green on red's row: red left and right, blue above and below.
                (false, true) => (2 * across, 4 * here, 2 * vertical),
                (true, false) => (2 * vertical, 4 * here, 2 * across),
            };
            gray.push(luma(red, green, blue, 4));
        }
    }
    GrayImage::from_raw(w as u32, h as u32, gray)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_codes_go_both_ways() {
        for format in PixelFormat::ALL {
            assert_eq!(PixelFormat::from_name(format.name()), Some(format));
            assert_eq!(PixelFormat::from_pfnc(format.pfnc()), Some(format));
            assert!(ACCEPTED_PIXEL_FORMATS.contains(format.name()));
        }
        assert_eq!(
            PixelFormat::from_name("RGB8Packed"),
            Some(PixelFormat::Rgb8)
        );
        assert_eq!(PixelFormat::from_name("Mono12"), None);
        // PFNC: 8 or 16 or 24 bits per pixel in bits 16..24 of the code.
        for format in PixelFormat::ALL {
            assert_eq!(
                (format.pfnc() >> 16) & 0xff,
                8 * format.bytes_per_pixel() as u32
            );
        }
    }

    #[test]
    fn mono_frames_drop_the_padding_and_keep_the_high_byte() {
        let data = [1, 2, 3, 0xee, 4, 5, 6];
        let gray = to_gray(PixelFormat::Mono8, &data, 3, 2, 4).unwrap();
        assert_eq!(gray.as_raw(), &vec![1, 2, 3, 4, 5, 6]);
        assert!(to_gray(PixelFormat::Mono8, &data[..6], 3, 2, 4).is_none());
        // 0x1234 and 0xff01, little-endian.
        let words = [0x34, 0x12, 0x01, 0xff];
        let gray = to_gray(PixelFormat::Mono16, &words, 2, 1, 4).unwrap();
        assert_eq!(gray.as_raw(), &vec![0x12, 0xff]);
    }

    #[test]
    fn colour_frames_give_the_bt601_luma() {
        // Pure red, green, blue and white: 0.299, 0.587, 0.114 and 1 of full scale.
        let rgb = [255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255];
        let gray = to_gray(PixelFormat::Rgb8, &rgb, 4, 1, 12).unwrap();
        assert_eq!(gray.as_raw(), &vec![77, 149, 29, 255]);
        let gray = to_gray(PixelFormat::Bgr8, &rgb, 4, 1, 12).unwrap();
        assert_eq!(gray.as_raw(), &vec![29, 149, 77, 255]);
    }

    /// A Bayer mosaic of a scene of one colour (r, g, b) everywhere, in `format`'s layout.
    fn mosaic(format: PixelFormat, w: usize, h: usize, rgb: (u8, u8, u8)) -> Vec<u8> {
        let (rx, ry) = format.red_in_tile().unwrap();
        (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| match (x % 2 == rx, y % 2 == ry) {
                    (true, true) => rgb.0,
                    (false, false) => rgb.2,
                    _ => rgb.1,
                })
            })
            .collect()
    }

    #[test]
    fn a_bayer_frame_of_one_colour_is_that_colour_s_luma_everywhere() {
        for format in [
            PixelFormat::BayerRg8,
            PixelFormat::BayerGr8,
            PixelFormat::BayerGb8,
            PixelFormat::BayerBg8,
        ] {
            for rgb in [(200, 100, 50), (0, 255, 0), (255, 0, 255)] {
                let data = mosaic(format, 6, 4, rgb);
                let gray = to_gray(format, &data, 6, 4, 6).unwrap();
                let expected = luma(rgb.0.into(), rgb.1.into(), rgb.2.into(), 1);
                assert!(
                    gray.pixels().all(|p| p[0] == expected),
                    "{format:?} {rgb:?}: {:?}, expected {expected}",
                    gray.as_raw()
                );
            }
        }
    }

    #[test]
    fn a_bayer_ramp_is_interpolated_between_its_samples() {
        // A gray ramp across x (each sample whatever its colour is 10 x): the bilinear
        // estimate of every colour at x is 10 x inside, and the luma of a gray is the gray.
        let (w, h) = (8usize, 4usize);
        let data: Vec<u8> = (0..h).flat_map(|_| (0..w).map(|x| 10 * x as u8)).collect();
        let gray = to_gray(PixelFormat::BayerGr8, &data, w as u32, h as u32, w).unwrap();
        for y in 0..h as u32 {
            for x in 1..w as u32 - 1 {
                assert_eq!(gray.get_pixel(x, y)[0], 10 * x as u8, "({x}, {y})");
            }
        }
        assert!(to_gray(PixelFormat::BayerGr8, &data, 1, 1, 1).is_none());
    }
}
