//! Measured scattering coefficients of Jensen, Marschner, Levoy and Hanrahan, "A Practical
//! Model for Subsurface Light Transport", SIGGRAPH 2001, Figure 5 (σ_s' and σ_a in mm⁻¹, RGB).
//! η = 1.3 for all but marble (1.5), as in common implementations.

/// One measured material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    /// Reduced scattering coefficient σ_s', mm⁻¹, RGB.
    pub sigma_s_prime: [f64; 3],
    /// Absorption coefficient σ_a, mm⁻¹, RGB.
    pub sigma_a: [f64; 3],
    /// Relative index of refraction.
    pub eta: f64,
}

const fn p(name: &'static str, s: [f64; 3], a: [f64; 3], eta: f64) -> Preset {
    Preset {
        name,
        sigma_s_prime: s,
        sigma_a: a,
        eta,
    }
}

/// The table of Jensen et al. 2001, Fig. 5.
pub const PRESETS: [Preset; 12] = [
    p("apple", [2.29, 2.39, 1.97], [0.0030, 0.0034, 0.046], 1.3),
    p("chicken1", [0.15, 0.21, 0.38], [0.015, 0.077, 0.19], 1.3),
    p("chicken2", [0.19, 0.25, 0.32], [0.018, 0.088, 0.20], 1.3),
    p("cream", [7.38, 5.47, 3.15], [0.0002, 0.0028, 0.0163], 1.3),
    p("ketchup", [0.18, 0.07, 0.03], [0.061, 0.97, 1.45], 1.3),
    p("marble", [2.19, 2.62, 3.00], [0.0021, 0.0041, 0.0071], 1.5),
    p("potato", [0.68, 0.70, 0.55], [0.0024, 0.0090, 0.12], 1.3),
    p("skimmilk", [0.70, 1.22, 1.90], [0.0014, 0.0025, 0.0142], 1.3),
    p("skin1", [0.74, 0.88, 1.01], [0.032, 0.17, 0.48], 1.3),
    p("skin2", [1.09, 1.59, 1.79], [0.013, 0.070, 0.145], 1.3),
    p("spectralon", [11.6, 20.4, 14.9], [0.0, 0.0, 0.0], 1.3),
    p("wholemilk", [2.55, 3.21, 3.77], [0.0011, 0.0024, 0.014], 1.3),
];

/// Looks a preset up by name, case-insensitively.
#[must_use]
pub fn find_preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name.eq_ignore_ascii_case(name))
}

/// The preset names, for error messages.
#[must_use]
pub fn preset_names() -> String {
    PRESETS.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_lookup_ignores_case() {
        assert_eq!(find_preset("SkimMilk").unwrap().name, "skimmilk");
        assert_eq!(find_preset("marble").unwrap().eta, 1.5);
        assert!(find_preset("granite").is_none());
    }
}
