//! The film: per-pixel sums of a frame and their AOVs (DESIGN.md §5).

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
        }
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

    /// Checks lengths and that no NaN or Inf reached the film (DESIGN.md §7).
    pub fn validate(&self) -> Result<(), String> {
        let n = self.width * self.height;
        super::check_len("film", "rgb", self.rgb.len(), n)?;
        super::check_len("film", "relerr", self.relerr.len(), n)?;
        super::check_len("film", "cut", self.cut.len(), n)?;
        super::check_len("film", "converged", self.converged.len(), n)?;
        if let Some(p) = self.rgb.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(format!("film.rgb[{p}] = {:?} is not finite", self.rgb[p]));
        }
        super::check_finite("film", "relerr", &self.relerr)
    }
}
