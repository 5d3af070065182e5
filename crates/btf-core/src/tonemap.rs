//! Tone mapping and the sRGB transfer function. Separate from sampling: the sampler returns
//! linear RGB, and display code calls [`ToneMap::apply`].
//!
//! Every function here is total: negative, NaN and infinite inputs give finite outputs in
//! `[0, 1]` (NaN counts as 0, +inf as the curve's white).

use serde::{Deserialize, Serialize};
use std::str::FromStr;
use std::sync::OnceLock;

/// A tone curve from scene-linear RGB to display-encoded (sRGB) RGB in `[0, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToneMap {
    /// Clamp to `[0, 1]` and sRGB-encode.
    #[default]
    None,
    /// The thesis's curve (Jim Hejl and Richard Burgess-Dawson): `c = max(0, x - 0.004)`,
    /// `c (6.2c + 0.5) / (c (6.2c + 1.7) + 0.06)`. Its output is already display-encoded.
    HejlBurgessDawson,
    /// Stephen Hill's fit of the ACES reference rendering and output transforms (sRGB primaries
    /// in and out), followed by the sRGB encoding: the modern filmic curve.
    AcesFitted,
}

impl FromStr for ToneMap {
    type Err = crate::names::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "none" => Ok(ToneMap::None),
            "hejl" | "filmic" | "thesis" => Ok(ToneMap::HejlBurgessDawson),
            "aces" => Ok(ToneMap::AcesFitted),
            _ => Err(crate::names::UnknownName::new(
                "tone map",
                s,
                "none, hejl or aces",
            )),
        }
    }
}

/// Replaces NaN by 0 and clamps to `[0, f32::MAX]` (keeps +inf out of the curves).
fn sanitize(x: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(0.0, f32::MAX)
    }
}

impl ToneMap {
    /// Tone-maps linear `rgb` scaled by `exposure`, returning display-encoded values in `[0, 1]`.
    pub fn apply(self, rgb: [f32; 3], exposure: f32) -> [f32; 3] {
        let exposure = sanitize(exposure);
        let scaled = rgb.map(|c| sanitize(sanitize(c) * exposure));
        match self {
            ToneMap::None => scaled.map(srgb_encode),
            ToneMap::HejlBurgessDawson => scaled.map(hejl_burgess_dawson),
            ToneMap::AcesFitted => aces_fitted(scaled).map(srgb_encode),
        }
    }
}

/// The thesis's filmic curve (output in display gamma).
pub fn hejl_burgess_dawson(x: f32) -> f32 {
    let c = (sanitize(x) - 0.004).max(0.0);
    if c > 1e6 {
        // The rational function tends to 6.2/6.2 = 1; avoid inf/inf for huge inputs.
        return 1.0;
    }
    let y = c * (6.2 * c + 0.5) / (c * (6.2 * c + 1.7) + 0.06);
    y.clamp(0.0, 1.0)
}

/// Stephen Hill's ACES fit (`BakingLab`, MIT): input matrix, RRT+ODT rational fit, output
/// matrix. Linear sRGB in, linear sRGB out, clamped to `[0, 1]`.
pub fn aces_fitted(rgb: [f32; 3]) -> [f32; 3] {
    const INPUT: [[f32; 3]; 3] = [
        [0.59719, 0.35458, 0.04823],
        [0.07600, 0.90834, 0.01566],
        [0.02840, 0.13383, 0.83777],
    ];
    const OUTPUT: [[f32; 3]; 3] = [
        [1.60475, -0.53108, -0.07367],
        [-0.10208, 1.10813, -0.00605],
        [-0.00327, -0.07276, 1.07602],
    ];
    let mul = |m: &[[f32; 3]; 3], v: [f32; 3]| {
        [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
    };
    let rrt_odt = |v: f32| {
        if v > 1e6 {
            return 1.0 / 0.983_729; // the fit's limit for large inputs; avoids inf / inf
        }
        let a = v * (v + 0.024_578_6) - 0.000_090_537;
        let b = v * (0.983_729 * v + 0.432_951) + 0.238_081;
        a / b
    };
    let v = mul(&INPUT, rgb.map(sanitize)).map(rrt_odt);
    mul(&OUTPUT, v).map(|c| sanitize(c).min(1.0))
}

/// The sRGB encoding (linear to display), clamped to `[0, 1]`.
pub fn srgb_encode(linear: f32) -> f32 {
    let x = sanitize(linear).min(1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// The sRGB decoding (display to linear), clamped to `[0, 1]`.
pub fn srgb_decode(encoded: f32) -> f32 {
    let x = sanitize(encoded).min(1.0);
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear values of the 256 sRGB 8-bit codes (what a GPU's `*UnormSrgb` format decodes to).
pub fn srgb8_to_linear_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_decode(i as f32 / 255.0)))
}

/// Encodes linear `x` to the nearest sRGB 8-bit code.
pub fn linear_to_srgb8(x: f32) -> u8 {
    (srgb_encode(x) * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn srgb_reference_values() {
        // IEC 61966-2-1: 0.5 linear encodes to 0.7354; code 128 decodes to 0.2158605.
        assert!((srgb_encode(0.5) - 0.735_357).abs() < 1e-5);
        assert!((srgb8_to_linear_table()[128] - 0.215_860_5).abs() < 1e-6);
        assert_eq!(srgb8_to_linear_table()[0], 0.0);
        assert_eq!(srgb8_to_linear_table()[255], 1.0);
        for code in 0..=255u8 {
            assert_eq!(
                linear_to_srgb8(srgb8_to_linear_table()[code as usize]),
                code
            );
        }
    }

    #[test]
    fn hejl_reference_values() {
        assert_eq!(hejl_burgess_dawson(0.0), 0.0);
        assert_eq!(hejl_burgess_dawson(0.004), 0.0);
        // c = 0.996: 0.996 * 6.6752 / (0.996 * 7.8752 + 0.06) = 0.841188
        assert!((hejl_burgess_dawson(1.0) - 0.841_188).abs() < 1e-5);
        assert!(hejl_burgess_dawson(1e6) > 0.99);
    }

    #[test]
    fn aces_reference_values() {
        // Hill's fit maps black to black and saturates to white.
        let black = aces_fitted([0.0; 3]);
        assert!(black.iter().all(|c| *c < 1e-3));
        let white = aces_fitted([1e4; 3]);
        assert!(white.iter().all(|c| *c > 0.99));
        // Grey stays grey (both matrices have rows summing to ~1), and 0.18 maps to
        // (0.18 * 0.2045786 - 0.000090537) / (0.18 * 0.6100222 + 0.238081) = 0.105591.
        let grey = aces_fitted([0.18; 3]);
        assert!(
            grey.iter().all(|c| (c - 0.105_591).abs() < 2e-5),
            "{grey:?}"
        );
        // Monotonic on grey.
        let mut last = -1.0;
        for k in 0..100 {
            let v = aces_fitted([k as f32 * 0.1; 3])[1];
            assert!(v >= last);
            last = v;
        }
    }

    proptest! {
        #[test]
        fn tone_maps_are_total(r in prop_oneof![-1e6f32..1e6, Just(1e-6), Just(1e6), Just(f32::MAX), Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)],
                               e in prop_oneof![0.0f32..1e3, Just(f32::NAN), Just(f32::INFINITY)]) {
            for tm in [ToneMap::None, ToneMap::HejlBurgessDawson, ToneMap::AcesFitted] {
                let out = tm.apply([r, 0.5, 1e6], e);
                for c in out {
                    prop_assert!(c.is_finite() && (0.0..=1.0).contains(&c), "{:?} {} -> {:?}", tm, r, out);
                }
            }
        }
    }
}
