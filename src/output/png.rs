//! 8-bit sRGB PNG output: the tone-mapped preview of the beauty (docs/design.md §5) and raw RGB heat maps
//! (the false-colour relative-error image).
//!
//! Tone mapping is deliberately plain: scale by the exposure, clamp to [0, 1], apply the sRGB
//! OETF. A curve such as x/(1+x) would hide how far a pixel is from the reference, and the
//! preview is for judging a render, not for display; the EXR keeps the full range.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use super::{pixel_count, write_atomic};
use crate::error::{Error, Result};

/// The luminance that [`auto_exposure`] maps the 90th percentile to: just below white, so the
/// brightest 10% (visible emitters, highlights) may clip but the rest keeps its contrast. The
/// 99th percentile was tried first: in the Cornell scene the light covers 1% of the image and
/// the room came out nearly black.
const AUTO_EXPOSURE_TARGET: f64 = 0.8;

/// Rec. 709 luminance of linear RGB (ITU-R BT.709-6, item 3.2), in f64.
#[inline]
#[must_use]
fn luminance(p: [f32; 3]) -> f64 {
    0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])
}

/// The sRGB OETF (IEC 61966-2-1:1999, §5.2, the inverse of eq. 5) of a linear value, quantised
/// to 8 bits by rounding. Values are clamped to [0, 1] first; NaN and negatives become 0.
#[inline]
#[must_use]
fn linear_to_srgb8(x: f32) -> u8 {
    // `x > 0.0` is false for NaN, so NaN takes the 0 branch.
    let x = if x > 0.0 { f64::from(x.min(1.0)) } else { 0.0 };
    let v = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    // v is in [0, 1], so the cast cannot saturate.
    (v * 255.0).round() as u8
}

/// Writes the tone-mapped preview PNG `path` atomically (see [`super::write_atomic`]).
///
/// Reads: `rgb`, linear RGB (`width * height` pixels, row-major, top row first).
/// Writes: an 8-bit sRGB PNG where each channel is `srgb_oetf(clamp(value * exposure, 0, 1))`;
/// NaN and negative values become 0, +∞ becomes 255.
///
/// # Errors
/// Without writing anything: a non-finite or negative `exposure` (a usage error), an empty image
/// or an `rgb` of the wrong length. An I/O error naming `path` if the file cannot be written.
pub fn write_png_preview(path: &Path, width: usize, height: usize, rgb: &[[f32; 3]], exposure: f32) -> Result<()> {
    if !(exposure.is_finite() && exposure >= 0.0) {
        return Err(Error::usage(format!(
            "{}: exposure {exposure}: must be a finite number ≥ 0",
            path.display()
        )));
    }
    let n = pixel_count(path, width, height)?;
    if rgb.len() != n {
        return Err(Error::input(
            path,
            "RGB buffer",
            format!("{} pixels, expected {width}x{height} = {n}", rgb.len()),
        ));
    }
    let rgb8: Vec<u8> = rgb
        .iter()
        .flat_map(|p| p.map(|c| linear_to_srgb8(c * exposure)))
        .collect();
    write_png_rgb8(path, width, height, &rgb8)
}

/// The exposure to use when the user gives none.
///
/// Reads: `rgb`, linear RGB. Returns the exposure that maps the 90th percentile (nearest rank)
/// of Rec. 709 luminance, taken over the pixels with positive finite luminance, to 0.8; 1.0 when
/// there is no such pixel (an empty or all-black image). The result is finite and positive.
#[must_use]
pub fn auto_exposure(rgb: &[[f32; 3]]) -> f32 {
    let mut lum: Vec<f64> = rgb
        .iter()
        .map(|&p| luminance(p))
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    if lum.is_empty() {
        return 1.0;
    }
    // Nearest rank: the smallest value with at least 90% of the values at or below it.
    let rank = (0.90 * lum.len() as f64).ceil() as usize;
    let (_, p90, _) = lum.select_nth_unstable_by(rank.max(1) - 1, f64::total_cmp);
    // A subnormal p90 would give an exposure beyond f32; clamp to the largest finite one.
    (AUTO_EXPOSURE_TARGET / *p90).min(f64::from(f32::MAX)) as f32
}

/// Writes the PNG `path` atomically (see [`super::write_atomic`]).
///
/// Reads: `rgb8`, 8-bit sRGB-encoded RGB triples (`width * height * 3` bytes, row-major, top row
/// first). Writes: an 8-bit RGB PNG tagged sRGB, with those pixels as they are.
///
/// # Errors
/// Without writing anything: an empty image, a size beyond PNG's 2³¹−1 limit or an `rgb8` of the
/// wrong length. An I/O error naming `path` if the file cannot be written.
pub fn write_png_rgb8(path: &Path, width: usize, height: usize, rgb8: &[u8]) -> Result<()> {
    let n = pixel_count(path, width, height)?;
    // PNG limits each dimension to 2^31 - 1 (PNG spec, §11.2.2).
    let limit = (1u32 << 31) - 1;
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(Error::input(
            path,
            "image size",
            format!("{width}x{height}: too large for PNG"),
        ));
    };
    if w > limit || h > limit {
        return Err(Error::input(
            path,
            "image size",
            format!("{width}x{height}: too large for PNG"),
        ));
    }
    if n.checked_mul(3) != Some(rgb8.len()) {
        return Err(Error::input(
            path,
            "RGB8 buffer",
            format!("{} bytes, expected 3 x {width}x{height} = {}", rgb8.len(), 3 * n),
        ));
    }
    write_atomic(path, |temp| {
        let file = File::create(temp).map_err(|e| Error::io(path, e))?;
        let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header().map_err(|e| Error::io(path, e))?;
        writer.write_image_data(rgb8).map_err(|e| Error::io(path, e))?;
        // `finish` writes IEND and flushes the BufWriter; dropping would swallow its errors.
        writer.finish().map_err(|e| Error::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_dir::TestDir;
    use super::*;

    /// Decodes an 8-bit RGB PNG into (width, height, bytes).
    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let decoder = png::Decoder::new(std::io::BufReader::new(File::open(path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// The sRGB OETF written out independently, straight from IEC 61966-2-1.
    fn srgb_reference(x: f64) -> u8 {
        let v = if x <= 0.0031308 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        };
        (v * 255.0).round() as u8
    }

    #[test]
    fn png_preview_decodes_to_size_and_srgb_formula() {
        let dir = TestDir::new("png-preview");
        let path = dir.path().join("preview.png");
        // 3x2; exposure 2 so that the formula is applied to value * 2.
        let rgb = [
            [0.0, 0.5, 0.25],
            [0.001, 0.1, 0.01],
            [0.4, 0.0015, 0.3],
            [-1.0, f32::NAN, 5.0],
            [f32::INFINITY, 0.0001, 0.2],
            [0.05, 0.125, 0.45],
        ];
        write_png_preview(&path, 3, 2, &rgb, 2.0).unwrap();
        assert_eq!(dir.entries(), ["preview.png"]);
        let (w, h, bytes) = decode(&path);
        assert_eq!((w, h), (3, 2));
        let flat: Vec<f32> = rgb.iter().flatten().copied().collect();
        for (i, (&x, &got)) in flat.iter().zip(&bytes).enumerate() {
            let scaled = f64::from(x) * 2.0;
            let want = if scaled.is_nan() {
                0
            } else {
                srgb_reference(scaled.clamp(0.0, 1.0))
            };
            assert_eq!(got, want, "byte {i}, linear {x}");
        }
        // Fixed points of the curve, by hand: 0 → 0, 1 → 255, 0.5 → 188, 0.002 → 7.
        assert_eq!(&bytes[0..3], &[0, 255, 188]);
        assert_eq!(bytes[4], srgb_reference(0.2));
        assert_eq!(linear_to_srgb8(0.002), 7);
        // NaN and negatives become 0, +inf and overexposed values 255.
        assert_eq!(&bytes[9..12], &[0, 0, 255]);
        assert_eq!(bytes[12], 255);
    }

    #[test]
    fn png_preview_one_pixel_decodes() {
        let dir = TestDir::new("png-one");
        let path = dir.path().join("one.png");
        write_png_preview(&path, 1, 1, &[[0.18, 0.18, 0.18]], 1.0).unwrap();
        let (w, h, bytes) = decode(&path);
        assert_eq!((w, h), (1, 1));
        assert_eq!(bytes, [srgb_reference(f64::from(0.18f32)); 3]);
    }

    #[test]
    fn png_preview_bad_exposure_or_length_errors_and_leaves_nothing() {
        let dir = TestDir::new("png-bad");
        let path = dir.path().join("bad.png");
        let rgb = [[0.5; 3]; 4];
        assert!(write_png_preview(&path, 2, 2, &rgb, f32::NAN).is_err());
        assert!(write_png_preview(&path, 2, 2, &rgb, -1.0).is_err());
        assert!(write_png_preview(&path, 3, 2, &rgb, 1.0).is_err());
        assert!(write_png_preview(&path, 0, 0, &[], 1.0).is_err());
        assert!(write_png_rgb8(&path, 2, 2, &[0; 11]).is_err());
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn png_rgb8_writes_bytes_unchanged() {
        let dir = TestDir::new("png-rgb8");
        let path = dir.path().join("heat.png");
        let bytes: Vec<u8> = (0..2 * 3 * 3).map(|i| (i * 14) as u8).collect();
        write_png_rgb8(&path, 2, 3, &bytes).unwrap();
        assert_eq!(decode(&path), (2, 3, bytes));
    }

    #[test]
    fn auto_exposure_black_or_empty_is_one() {
        assert_eq!(auto_exposure(&[]), 1.0);
        assert_eq!(auto_exposure(&[[0.0; 3]; 10]), 1.0);
        assert_eq!(auto_exposure(&[[-1.0, 0.0, 0.0], [f32::NAN; 3]]), 1.0);
    }

    #[test]
    fn auto_exposure_maps_p90_of_nonzero_to_0_8() {
        // Grey pixels have luminance equal to their value (the weights sum to 1); relative
        // tolerance 1e-6 covers the f32 rounding of the result.
        let close = |got: f32, want: f32| (got - want).abs() <= 1e-6 * want;
        assert!(close(auto_exposure(&[[2.0; 3]]), 0.4));
        // Zeros are ignored: the percentile is over the lit pixels only.
        let mut half = vec![[0.0; 3]; 500];
        half.extend([[2.0; 3]; 500]);
        assert!(close(auto_exposure(&half), 0.4));
        // 100 outliers in 1000 lie above the 90th percentile (rank 900 of 1000).
        let mut img = vec![[1.0; 3]; 900];
        img.extend([[1000.0; 3]; 100]);
        assert!(close(auto_exposure(&img), 0.8));
        // 101 outliers reach it.
        let mut img = vec![[1.0; 3]; 899];
        img.extend([[1000.0; 3]; 101]);
        assert!(close(auto_exposure(&img), 0.0008));
        // Rec. 709 weights: pure green of 1 has luminance 0.7152.
        assert!(close(auto_exposure(&[[0.0, 1.0, 0.0]]), (0.8 / 0.7152) as f32));
    }
}
