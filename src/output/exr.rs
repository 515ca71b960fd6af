//! OpenEXR output and input: the f32 RGB beauty with one f32 channel per AOV (docs/design.md §5), and a
//! reader for reference images and renders to compare against.
//!
//! Files are written with ZIP compression in blocks of 16 scan lines (lossless, so a file read
//! back is bit-identical to what was rendered — the comparison of §6 and the window merge of §8
//! rely on that).

use std::path::Path;

use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes, ReadChannels, ReadLayers, SmallVec,
    WritableImage,
};

use exr::meta::attribute::{AttributeValue, Text};

use super::{pixel_count, write_atomic};
use crate::error::{Error, Result};

/// One single-channel AOV layer: `values` holds one value per pixel, row-major, top row first.
#[derive(Debug, Clone, Copy)]
pub struct Aov<'a> {
    /// The channel name in the file, e.g. `"relerr"`, `"cut"`, `"converged"`.
    pub name: &'a str,
    pub values: &'a [f32],
}

/// An image read back from an EXR file; every buffer holds `width * height` values, row-major,
/// top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct ExrImage {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
    /// Every channel not used for `rgb`, by name, in the file's (alphabetical) order.
    pub channels: Vec<(String, Vec<f32>)>,
}

/// Writes the EXR file `path` atomically (see [`super::write_atomic`]).
///
/// Reads: `rgb` (`width * height` pixels, row-major, top row first) and each AOV's values.
/// Writes: one layer with f32 channels `R`, `G`, `B` and one f32 channel per AOV, named after it.
///
/// # Errors
/// Without writing anything: an empty image, a buffer whose length is not `width * height`, an
/// AOV name that is empty, repeated or one of `R`, `G`, `B`, or a non-finite value (the film
/// never holds one, docs/design.md §7, and [`read_exr`] would reject the file). An I/O error naming
/// `path` if the file cannot be written.
pub fn write_exr(path: &Path, width: usize, height: usize, rgb: &[[f32; 3]], aovs: &[Aov]) -> Result<()> {
    write_exr_with_header(path, width, height, rgb, aovs, &[])
}

/// A header attribute's value ([`write_exr_with_header`]).
#[derive(Debug, Clone, PartialEq)]
pub enum HeaderValue {
    Text(String),
    F64(f64),
    I32(i32),
}

/// As [`write_exr`], with extra header attributes (name, value), as renderers record their
/// settings (pbrt-v4 writes e.g. `renderTimeSeconds`). Text is stored as ASCII: other
/// characters become `?`, because the EXR text type is not UTF-8.
///
/// # Errors
/// As [`write_exr`]; also an empty or repeated attribute name.
pub fn write_exr_with_header(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[[f32; 3]],
    aovs: &[Aov],
    header: &[(String, HeaderValue)],
) -> Result<()> {
    let n = pixel_count(path, width, height)?;
    if rgb.len() != n {
        return Err(Error::input(
            path,
            "RGB buffer",
            format!("{} pixels, expected {width}x{height} = {n}", rgb.len()),
        ));
    }
    if let Some(i) = rgb.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(Error::input(
            path,
            format!("RGB at pixel ({}, {})", i % width, i / width),
            format!("non-finite value {:?}", rgb[i]),
        ));
    }
    for (k, aov) in aovs.iter().enumerate() {
        let item = || format!("AOV {:?}", aov.name);
        if aov.name.is_empty() || matches!(aov.name, "R" | "G" | "B") {
            return Err(Error::input(path, item(), "reserved or empty channel name"));
        }
        if aovs[..k].iter().any(|other| other.name == aov.name) {
            return Err(Error::input(path, item(), "channel name given twice"));
        }
        if aov.values.len() != n {
            return Err(Error::input(
                path,
                item(),
                format!("{} values, expected {width}x{height} = {n}", aov.values.len()),
            ));
        }
        if let Some(i) = aov.values.iter().position(|v| !v.is_finite()) {
            return Err(Error::input(
                path,
                format!("{} at pixel ({}, {})", item(), i % width, i / width),
                format!("non-finite value {}", aov.values[i]),
            ));
        }
    }

    let component = |c: usize| FlatSamples::F32(rgb.iter().map(|p| p[c]).collect());
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::with_capacity(3 + aovs.len());
    list.push(AnyChannel::new("R", component(0)));
    list.push(AnyChannel::new("G", component(1)));
    list.push(AnyChannel::new("B", component(2)));
    for aov in aovs {
        list.push(AnyChannel::new(aov.name, FlatSamples::F32(aov.values.to_vec())));
    }
    let mut attributes = LayerAttributes::default();
    for (k, (name, value)) in header.iter().enumerate() {
        if name.is_empty() || header[..k].iter().any(|(other, _)| other == name) {
            return Err(Error::input(
                path,
                format!("header attribute {name:?}"),
                "empty or given twice",
            ));
        }
        let text = |t: &str| {
            let ascii: String = t.chars().map(|c| if c.is_ascii() { c } else { '?' }).collect();
            Text::new_or_none(ascii)
        };
        let value = match value {
            HeaderValue::Text(t) => AttributeValue::Text(
                text(t).ok_or_else(|| Error::input(path, format!("header attribute {name:?}"), "text too long"))?,
            ),
            HeaderValue::F64(v) => AttributeValue::F64(*v),
            HeaderValue::I32(v) => AttributeValue::I32(*v),
        };
        let key =
            text(name).ok_or_else(|| Error::input(path, format!("header attribute {name:?}"), "name too long"))?;
        attributes.other.insert(key, value);
    }
    let layer = Layer::new(
        (width, height),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list),
    );
    let image = Image::from_layer(layer);
    write_atomic(path, |temp| image.write().to_file(temp).map_err(|e| exr_error(path, e)))
}

/// Reads the first layer of the EXR file `path`.
///
/// Reads: the file `path`; f16, f32 and u32 channels are converted to f32.
/// Writes: nothing. `R`, `G`, `B` go into `rgb` (a missing `G` or `B` copies `R`; without `R`, a
/// single `Y` channel fills all three), every other channel into `channels` by name.
///
/// # Errors
/// Naming `path`: a missing or unreadable file, a file that is not a valid EXR, no `R` or `Y`
/// channel, a subsampled channel, or a non-finite value (named by channel and pixel).
pub fn read_exr(path: &Path) -> Result<ExrImage> {
    read_exr_with_header(path).map(|(image, _)| image)
}

/// As [`read_exr`], with the layer's other header attributes (those [`write_exr_with_header`]
/// writes): text, f64, f32 (as f64) and i32 values; attributes of other types are left out.
///
/// # Errors
/// As [`read_exr`].
pub fn read_exr_with_header(path: &Path) -> Result<(ExrImage, Vec<(String, HeaderValue)>)> {
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| exr_error(path, e))?;
    let layer = image.layer_data;
    let mut header: Vec<(String, HeaderValue)> = layer
        .attributes
        .other
        .iter()
        .filter_map(|(name, value)| {
            let v = match value {
                AttributeValue::Text(t) => HeaderValue::Text(t.to_string()),
                AttributeValue::F64(v) => HeaderValue::F64(*v),
                AttributeValue::F32(v) => HeaderValue::F64(f64::from(*v)),
                AttributeValue::I32(v) => HeaderValue::I32(*v),
                _ => return None,
            };
            Some((name.to_string(), v))
        })
        .collect();
    header.sort_by(|a, b| a.0.cmp(&b.0));
    let (width, height) = (layer.size.width(), layer.size.height());
    let n = pixel_count(path, width, height)?;

    let mut channels = Vec::with_capacity(layer.channel_data.list.len());
    for channel in layer.channel_data.list {
        let name = channel.name.to_string();
        let values: Vec<f32> = match channel.sample_data {
            FlatSamples::F16(v) => v.into_iter().map(f32::from).collect(),
            FlatSamples::F32(v) => v,
            FlatSamples::U32(v) => v.into_iter().map(|x| x as f32).collect(),
        };
        if values.len() != n {
            return Err(Error::input(
                path,
                format!("channel {name:?}"),
                format!(
                    "{} samples for {width}x{height} pixels (subsampled channels are not supported)",
                    values.len()
                ),
            ));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::input(
                path,
                format!("channel {name:?} at pixel ({}, {})", i % width, i / width),
                format!("non-finite value {}", values[i]),
            ));
        }
        channels.push((name, values));
    }

    let mut take = |name: &str| {
        let i = channels.iter().position(|(n, _)| n == name)?;
        Some(channels.remove(i).1)
    };
    let (r, g, b) = match take("R") {
        Some(r) => (r, take("G"), take("B")),
        None => match take("Y") {
            Some(y) => (y, None, None),
            None => return Err(Error::input(path, "channels", "no R or Y channel")),
        },
    };
    let rgb = match (g, b) {
        (Some(g), Some(b)) => (0..n).map(|i| [r[i], g[i], b[i]]).collect(),
        (Some(g), None) => (0..n).map(|i| [r[i], g[i], r[i]]).collect(),
        (None, Some(b)) => (0..n).map(|i| [r[i], r[i], b[i]]).collect(),
        (None, None) => r.iter().map(|&v| [v; 3]).collect(),
    };
    Ok((
        ExrImage {
            width,
            height,
            rgb,
            channels,
        },
        header,
    ))
}

/// Maps an error of the `exr` crate on `path` to ours: the operating system's refusals are I/O
/// errors, anything about the contents is bad input.
fn exr_error(path: &Path, err: exr::error::Error) -> Error {
    match err {
        exr::error::Error::Io(e) => Error::io(path, e),
        other => Error::input(path, "EXR", other),
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_dir::TestDir;
    use super::*;
    use exr::prelude::f16;

    fn bits(values: &[f32]) -> Vec<u32> {
        values.iter().map(|v| v.to_bits()).collect()
    }

    /// Values across the whole f32 range, with signed zeros and subnormals: a lossless round
    /// trip must keep every bit of them.
    fn varied(i: usize) -> f32 {
        const SPECIAL: [f32; 10] = [
            0.0,
            -0.0,
            1e-45,
            1.17e-38,
            1e-20,
            1.0,
            -2.5,
            3.0e38,
            f32::MAX,
            f32::MIN_POSITIVE,
        ];
        if i < SPECIAL.len() {
            SPECIAL[i]
        } else {
            // A deterministic spread of magnitudes from 1e-30 to 1e30.
            let t = (i as f32 * 0.618_034).fract();
            10f32.powf(60.0 * t - 30.0)
        }
    }

    #[test]
    fn exr_round_trip_varied_values_with_three_aovs_is_bit_identical() {
        let dir = TestDir::new("exr-round-trip");
        let path = dir.path().join("beauty.exr");
        let (w, h) = (7, 5);
        let rgb: Vec<[f32; 3]> = (0..w * h)
            .map(|i| [varied(i), varied(i + 11), varied(3 * i + 1)])
            .collect();
        let relerr: Vec<f32> = (0..w * h).map(|i| varied(i + 3)).collect();
        let cut: Vec<f32> = (0..w * h).map(|i| (i * 37) as f32).collect();
        let converged: Vec<f32> = (0..w * h).map(|i| (i % 2) as f32).collect();
        let aovs = [
            Aov {
                name: "relerr",
                values: &relerr,
            },
            Aov {
                name: "cut",
                values: &cut,
            },
            Aov {
                name: "converged",
                values: &converged,
            },
        ];
        write_exr(&path, w, h, &rgb, &aovs).unwrap();
        assert_eq!(dir.entries(), ["beauty.exr"]);

        let back = read_exr(&path).unwrap();
        assert_eq!((back.width, back.height), (w, h));
        let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        assert_eq!(bits(&flat(&back.rgb)), bits(&flat(&rgb)));
        let names: Vec<&str> = back.channels.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["converged", "cut", "relerr"]);
        for aov in &aovs {
            let (_, values) = back.channels.iter().find(|(n, _)| n == aov.name).unwrap();
            assert_eq!(bits(values), bits(aov.values), "{}", aov.name);
        }
    }

    #[test]
    fn exr_round_trip_one_pixel_no_aovs_is_bit_identical() {
        let dir = TestDir::new("exr-one-pixel");
        let path = dir.path().join("one.exr");
        write_exr(&path, 1, 1, &[[0.25, 1e-30, 7.0e20]], &[]).unwrap();
        let back = read_exr(&path).unwrap();
        assert_eq!((back.width, back.height), (1, 1));
        assert_eq!(bits(&back.rgb[0]), bits(&[0.25, 1e-30, 7.0e20]));
        assert!(back.channels.is_empty());
    }

    #[test]
    fn write_exr_wrong_length_errors_and_leaves_nothing() {
        let dir = TestDir::new("exr-wrong-length");
        let path = dir.path().join("bad.exr");
        let rgb = vec![[0.5; 3]; 6];
        let err = write_exr(&path, 3, 3, &rgb, &[]).unwrap_err();
        assert!(err.message.contains("bad.exr"), "{}", err.message);
        let short = vec![0.0; 8];
        let aovs = [Aov {
            name: "cut",
            values: &short,
        }];
        let err = write_exr(&path, 3, 2, &rgb, &aovs).unwrap_err();
        assert!(err.message.contains("\"cut\""), "{}", err.message);
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn write_exr_empty_image_errors_and_leaves_nothing() {
        let dir = TestDir::new("exr-empty");
        let path = dir.path().join("empty.exr");
        assert!(write_exr(&path, 0, 4, &[], &[]).is_err());
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn write_exr_bad_aov_name_or_nan_errors_and_leaves_nothing() {
        let dir = TestDir::new("exr-bad-aov");
        let path = dir.path().join("bad.exr");
        let rgb = vec![[0.5; 3]; 2];
        let ok = [1.0, 2.0];
        let nan = [1.0, f32::NAN];
        for aovs in [
            vec![Aov { name: "G", values: &ok }],
            vec![Aov { name: "", values: &ok }],
            vec![
                Aov {
                    name: "cut",
                    values: &ok,
                },
                Aov {
                    name: "cut",
                    values: &ok,
                },
            ],
            vec![Aov {
                name: "relerr",
                values: &nan,
            }],
        ] {
            assert!(write_exr(&path, 2, 1, &rgb, &aovs).is_err());
        }
        assert!(write_exr(&path, 2, 1, &[[0.0; 3], [f32::INFINITY, 0.0, 0.0]], &[]).is_err());
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn read_exr_missing_file_errors_naming_file() {
        let dir = TestDir::new("exr-missing");
        let path = dir.path().join("nowhere.exr");
        let err = read_exr(&path).unwrap_err();
        assert!(err.message.contains("nowhere.exr"), "{}", err.message);
    }

    #[test]
    fn read_exr_text_file_errors_naming_file() {
        let dir = TestDir::new("exr-text");
        let path = dir.path().join("notes.exr");
        std::fs::write(&path, "this is not an image\n").unwrap();
        let err = read_exr(&path).unwrap_err();
        assert!(err.message.contains("notes.exr"), "{}", err.message);
    }

    /// Writes a one-layer file with the given channels straight through the `exr` crate.
    fn write_raw(path: &Path, w: usize, h: usize, list: Vec<AnyChannel<FlatSamples>>) {
        let layer = Layer::new(
            (w, h),
            LayerAttributes::default(),
            Encoding::UNCOMPRESSED,
            AnyChannels::sort(SmallVec::from_vec(list)),
        );
        Image::from_layer(layer).write().to_file(path).unwrap();
    }

    #[test]
    fn read_exr_single_y_f16_fills_rgb() {
        let dir = TestDir::new("exr-y");
        let path = dir.path().join("grey.exr");
        let y: Vec<f16> = [0.5f32, 2.0, 0.0].map(f16::from_f32).to_vec();
        write_raw(&path, 3, 1, vec![AnyChannel::new("Y", FlatSamples::F16(y))]);
        let back = read_exr(&path).unwrap();
        assert_eq!(back.rgb, [[0.5; 3], [2.0; 3], [0.0; 3]]);
        assert!(back.channels.is_empty());
    }

    #[test]
    fn read_exr_r_only_copies_r_and_keeps_u32_channel() {
        let dir = TestDir::new("exr-r-only");
        let path = dir.path().join("red.exr");
        write_raw(
            &path,
            1,
            2,
            vec![
                AnyChannel::new("R", FlatSamples::F32(vec![1.5, 3.0])),
                AnyChannel::new("id", FlatSamples::U32(vec![7, 9])),
            ],
        );
        let back = read_exr(&path).unwrap();
        assert_eq!(back.rgb, [[1.5; 3], [3.0; 3]]);
        assert_eq!(back.channels, [("id".to_string(), vec![7.0, 9.0])]);
    }

    #[test]
    fn read_exr_no_r_or_y_errors_naming_file() {
        let dir = TestDir::new("exr-no-r");
        let path = dir.path().join("alpha.exr");
        write_raw(&path, 1, 1, vec![AnyChannel::new("A", FlatSamples::F32(vec![1.0]))]);
        let err = read_exr(&path).unwrap_err();
        assert!(err.message.contains("alpha.exr"), "{}", err.message);
    }

    #[test]
    fn read_exr_non_finite_value_errors_naming_file_and_pixel() {
        let dir = TestDir::new("exr-nan");
        let path = dir.path().join("nan.exr");
        write_raw(
            &path,
            2,
            1,
            vec![AnyChannel::new("R", FlatSamples::F32(vec![1.0, f32::INFINITY]))],
        );
        let err = read_exr(&path).unwrap_err();
        assert!(err.message.contains("nan.exr"), "{}", err.message);
        assert!(err.message.contains("(1, 0)"), "{}", err.message);
    }
}
