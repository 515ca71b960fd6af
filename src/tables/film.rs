//! The film: per-pixel sums of a frame and their AOVs (docs/design.md §5).

/// A crop window of the image, `[x0, x1) × [y0, y1)` in pixels (docs/design.md §8: windows
/// rendered separately merge into the same image as one render).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Window {
    /// The whole image.
    #[must_use]
    pub fn full(width: u32, height: u32) -> Self {
        Self {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// True if row-major pixel `p` of an image `width` wide lies inside.
    #[inline]
    #[must_use]
    pub fn contains(&self, p: u32, width: u32) -> bool {
        let (x, y) = (p % width, p / width);
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    /// Number of pixels inside.
    #[must_use]
    pub fn pixels(&self) -> u64 {
        u64::from(self.x1 - self.x0) * u64::from(self.y1 - self.y0)
    }
}

/// Pixel values of a frame, row-major, top row first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Film {
    pub width: usize,
    pub height: usize,
    /// Beauty, f64 sums.
    pub rgb: Vec<[f64; 3]>,
    /// Estimated relative error of each pixel (0 for exact methods).
    pub relerr: Vec<f32>,
    /// Cut size per pixel (triplets; 0 for methods without a cut).
    pub cut: Vec<f32>,
    /// 1 where the pixel met its stopping test (1 for exact methods).
    pub converged: Vec<f32>,
    /// Per pixel, the half-set differences of the discretisation estimate
    /// (`stages::discretisation`): empty unless the frame measures them
    /// ([`Film::measure_halves`]), so a large image does not carry 32 idle bytes a pixel.
    pub halves: Vec<Halves>,
    /// Which of [`Halves::d`]'s two differences the method measured: the irradiance points'
    /// halves, the VPLs' halves.
    pub halves_measured: [bool; 2],
}

/// A pixel's half-set differences, in luminance: split the irradiance points (or the VPLs
/// drawn at random) into two interleaved halves, render each at twice its weight, and take
/// half the difference of the two images, `(I_a − I_b)/2`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Halves {
    /// The differences: `[irradiance points, VPLs]`.
    pub d: [f64; 2],
    /// The variance of each as the method estimated it (0 for an exact sum).
    pub var: [f64; 2],
}

impl Film {
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Self {
            width,
            height,
            rgb: vec![[0.0; 3]; n],
            relerr: vec![0.0; n],
            cut: vec![0.0; n],
            converged: vec![1.0; n],
            halves: Vec::new(),
            halves_measured: [false; 2],
        }
    }

    /// Makes room for every pixel's half-set differences (all zero until a method writes them).
    pub fn measure_halves(&mut self) {
        self.halves = vec![Halves::default(); self.rgb.len()];
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.rgb.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rgb.is_empty()
    }

    /// The beauty as f32, for output.
    #[must_use]
    pub fn rgb_f32(&self) -> Vec<[f32; 3]> {
        self.rgb.iter().map(|p| p.map(|v| v as f32)).collect()
    }

    /// Checks lengths and that no NaN or Inf reached the film (docs/design.md §7).
    pub fn validate(&self) -> Result<(), String> {
        let n = self.width * self.height;
        super::check_len("film", "rgb", self.rgb.len(), n)?;
        super::check_len("film", "relerr", self.relerr.len(), n)?;
        super::check_len("film", "cut", self.cut.len(), n)?;
        super::check_len("film", "converged", self.converged.len(), n)?;
        if !self.halves.is_empty() {
            super::check_len("film", "halves", self.halves.len(), n)?;
        }
        if let Some(p) = self.rgb.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(format!("film.rgb[{p}] = {:?} is not finite", self.rgb[p]));
        }
        super::check_finite("film", "relerr", &self.relerr)
    }
}
