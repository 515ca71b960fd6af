//! The false-colour image of the relative luminance error (docs/design.md §5), with a colour bar.
//!
//! Scale: log10 of `|lum Î − lum I| / lum I` from 10⁻⁴ (bottom of the bar) to 1 (top); smaller
//! errors, exact zeros included, take the bottom colour and larger ones the top. The range is
//! fixed so that two heat maps can be compared by eye. Unlit pixels (docs/design.md §6) are grey.
//!
//! The colour map is viridis (van der Walt and Smith's perceptually uniform map, the default of
//! matplotlib), from the `colorous` crate: dark violet through blue and green to yellow. Its
//! lightness rises monotonically, so a larger error always reads as brighter, also in grey
//! scale and for the common forms of colour blindness.
//!
//! Tick labels and the title are drawn with a built-in 3×5 pixel font (digits, `.`, `-` and the
//! few capitals the labels need), scaled ×2: a PNG has no text, and a font crate for five labels
//! would be a dependency for little.

/// Smallest and largest error on the bar (log10).
pub const LOG_MIN: f64 = -4.0;
pub const LOG_MAX: f64 = 0.0;
/// The colour of unlit pixels.
pub const UNLIT_GREY: [u8; 3] = [128, 128, 128];
const BACKGROUND: [u8; 3] = [255, 255, 255];
const INK: [u8; 3] = [0, 0, 0];

/// The colour of position `t ∈ [0, 1]` on the map (clamped; NaN takes the bottom).
#[must_use]
pub fn colour_map(t: f64) -> [u8; 3] {
    let t = if t > 0.0 { t.min(1.0) } else { 0.0 };
    let c = colorous::VIRIDIS.eval_continuous(t);
    [c.r, c.g, c.b]
}

/// The colour of a relative error (its magnitude on the log scale).
#[must_use]
pub fn error_colour(rel: f64) -> [u8; 3] {
    let m = rel.abs();
    let t = if m > 0.0 {
        (m.log10() - LOG_MIN) / (LOG_MAX - LOG_MIN)
    } else {
        0.0
    };
    colour_map(t)
}

/// Glyphs of the built-in font: 5 rows of 3 bits, the high bit on the left.
fn glyph(ch: char) -> [u8; 5] {
    match ch {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' | 'S' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b001, 0b001, 0b001],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '.' => [0, 0, 0, 0, 0b010],
        '-' => [0, 0, 0b111, 0, 0],
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'C' => [0b111, 0b100, 0b100, 0b100, 0b111],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'G' => [0b111, 0b100, 0b101, 0b101, 0b111],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        _ => [0; 5],
    }
}

/// Pixel scale of the font and the advance of one character.
const FONT_SCALE: usize = 2;
const ADVANCE: usize = 4 * FONT_SCALE;
const TEXT_HEIGHT: usize = 5 * FONT_SCALE;

/// Width in pixels of `text` in the built-in font.
fn text_width(text: &str) -> usize {
    (text.chars().count() * ADVANCE).saturating_sub(FONT_SCALE)
}

/// An RGB8 canvas.
struct Canvas {
    width: usize,
    height: usize,
    rgb8: Vec<u8>,
}

impl Canvas {
    fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            self.rgb8[i..i + 3].copy_from_slice(&c);
        }
    }

    fn fill(&mut self, x0: usize, y0: usize, w: usize, h: usize, c: [u8; 3]) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x, y, c);
            }
        }
    }

    fn text(&mut self, x0: usize, y0: usize, text: &str) {
        for (k, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits >> (2 - col) & 1 == 1 {
                        self.fill(
                            x0 + k * ADVANCE + col * FONT_SCALE,
                            y0 + row * FONT_SCALE,
                            FONT_SCALE,
                            FONT_SCALE,
                            INK,
                        );
                    }
                }
            }
        }
    }
}

/// A heat map ready for [`crate::output::png::write_png_rgb8`].
#[derive(Debug, Clone)]
pub struct HeatMap {
    pub width: usize,
    pub height: usize,
    pub rgb8: Vec<u8>,
    /// Top-left corner of the image on the canvas, and its integer magnification (small images
    /// are enlarged by pixel replication so that the map can be read).
    pub image_origin: (usize, usize),
    pub scale: usize,
}

const MARGIN: usize = 8;
const BAR_WIDTH: usize = 16;
const TICK: usize = 4;
/// Gap between a tick and its label: wide enough that the tick does not read as a minus sign.
const TICK_GAP: usize = 6;
const TITLE: &str = "REL LUM ERROR";
const SCALE_LABEL: &str = "LOG SCALE";
const UNLIT_LABEL: &str = "UNLIT";
const TICK_LABELS: [&str; 5] = ["0.0001", "0.001", "0.01", "0.1", "1"];

/// Draws the heat map of `errors` (one per pixel of a `width` × `height` image, row-major; `None`
/// for an unlit pixel), from [`super::metrics::relative_luminance_errors`].
///
/// # Panics
/// If `errors.len() != width * height` (a caller's bug).
#[must_use]
pub fn draw(width: usize, height: usize, errors: &[Option<f64>]) -> HeatMap {
    assert_eq!(errors.len(), width * height, "one error per pixel");
    let scale = 256usize.div_ceil(width.max(height).max(1)).max(1);
    let (iw, ih) = (width * scale, height * scale);
    let bar_h = ih.max(160);
    let top = MARGIN + TEXT_HEIGHT + MARGIN;
    let label_w = TICK_LABELS.iter().map(|t| text_width(t)).max().unwrap_or(0);
    let bar_x = MARGIN + iw + 2 * MARGIN;
    let canvas_w = (bar_x + BAR_WIDTH + TICK + TICK_GAP + label_w + MARGIN)
        .max(MARGIN + text_width(TITLE) + MARGIN)
        .max(bar_x + text_width(SCALE_LABEL) + MARGIN);
    // Below the bar: the scale label, then the unlit swatch with its label.
    let swatch_y = top + bar_h + MARGIN + TEXT_HEIGHT + MARGIN;
    let canvas_h = (top + ih + MARGIN).max(swatch_y + TEXT_HEIGHT.max(BAR_WIDTH) + MARGIN);
    let mut c = Canvas {
        width: canvas_w,
        height: canvas_h,
        rgb8: BACKGROUND.repeat(canvas_w * canvas_h),
    };
    c.text(MARGIN, MARGIN, TITLE);
    for y in 0..height {
        for x in 0..width {
            let col = errors[y * width + x].map_or(UNLIT_GREY, error_colour);
            c.fill(MARGIN + x * scale, top + y * scale, scale, scale, col);
        }
    }
    // The bar: top row is t = 1.
    for row in 0..bar_h {
        let t = 1.0 - row as f64 / (bar_h - 1) as f64;
        c.fill(bar_x, top + row, BAR_WIDTH, 1, colour_map(t));
    }
    for (k, label) in TICK_LABELS.iter().enumerate() {
        // Tick k is at log10 = LOG_MIN + k.
        let t = k as f64 / (TICK_LABELS.len() - 1) as f64;
        let y = top + ((1.0 - t) * (bar_h - 1) as f64).round() as usize;
        c.fill(bar_x + BAR_WIDTH, y, TICK, 1, INK);
        let ty = y
            .saturating_sub(TEXT_HEIGHT / 2)
            .max(top.saturating_sub(TEXT_HEIGHT / 2));
        c.text(bar_x + BAR_WIDTH + TICK + TICK_GAP, ty, label);
    }
    c.text(bar_x, top + bar_h + MARGIN, SCALE_LABEL);
    c.fill(bar_x, swatch_y, BAR_WIDTH, BAR_WIDTH, UNLIT_GREY);
    c.text(
        bar_x + BAR_WIDTH + 4,
        swatch_y + (BAR_WIDTH - TEXT_HEIGHT) / 2,
        UNLIT_LABEL,
    );
    HeatMap {
        width: canvas_w,
        height: canvas_h,
        rgb8: c.rgb8,
        image_origin: (MARGIN, top),
        scale,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_map_lightness_rises_monotonically() {
        let lum = |c: [u8; 3]| 0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2]);
        let mut last = -1.0;
        for k in 0..=100 {
            let l = lum(colour_map(f64::from(k) / 100.0));
            assert!(l > last, "t = {k}/100: {l} after {last}");
            last = l;
        }
    }

    #[test]
    fn error_colour_clamps_both_ends_and_ignores_sign() {
        assert_eq!(error_colour(0.0), colour_map(0.0));
        assert_eq!(error_colour(1e-9), colour_map(0.0));
        assert_eq!(error_colour(50.0), colour_map(1.0));
        assert_eq!(error_colour(-0.01), error_colour(0.01));
        // 0.01 is two decades above 1e-4 of four: the middle of the bar.
        assert_eq!(error_colour(0.01), colour_map(0.5));
    }

    #[test]
    fn heatmap_places_pixels_and_unlit_grey() {
        let errs = [Some(0.01), None, Some(1.0), Some(0.0)];
        let h = draw(2, 2, &errs);
        assert_eq!(h.rgb8.len(), 3 * h.width * h.height);
        let at = |x: usize, y: usize| {
            let (ox, oy) = h.image_origin;
            let i = 3 * ((oy + y * h.scale + h.scale / 2) * h.width + ox + x * h.scale + h.scale / 2);
            [h.rgb8[i], h.rgb8[i + 1], h.rgb8[i + 2]]
        };
        assert_eq!(at(0, 0), colour_map(0.5));
        assert_eq!(at(1, 0), UNLIT_GREY);
        assert_eq!(at(0, 1), colour_map(1.0));
        assert_eq!(at(1, 1), colour_map(0.0));
        // The title and the tick labels put black ink on the canvas.
        assert!(h.rgb8.chunks(3).any(|p| p == INK));
    }
}
