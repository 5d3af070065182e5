//! How a per-channel factorisation's three channels encode colour (Bonn's DFMF colour models),
//! and the decode the shader twins: linear RGB, or log-luminance YUV.

use serde::{Deserialize, Serialize};

/// The loader's offset that keeps log-luminance finite at black (`DRR_EPS` in WGSL too).
pub const DRR_EPS: f32 = 1e-5;

/// How the three channels encode colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorModel {
    /// Linear RGB.
    Rgb,
    /// Channel 0 is `ln(Y + 1e-5)`, channels 1 and 2 are U/Y and V/Y (colour model 11).
    LogYuv,
}

impl ColorModel {
    /// Linear RGB of the three channels' values, as the reference loader decodes them: RGB as it
    /// is (it may be negative), log-luminance YUV clamped to `[0, 1]`; non-finite values are 0.
    #[inline]
    pub fn to_rgb(self, c: [f32; 3]) -> [f32; 3] {
        let rgb = match self {
            ColorModel::Rgb => c,
            ColorModel::LogYuv => {
                let y = c[0].min(80.0).exp() - DRR_EPS;
                let (u, v) = (c[1] * y + DRR_EPS, c[2] * y + DRR_EPS);
                [
                    y + 1.13983 * v,
                    y - 0.39465 * u - 0.5806 * v,
                    y + 2.03211 * u,
                ]
                .map(|x| x.clamp(0.0, 1.0))
            }
        };
        rgb.map(|x| if x.is_finite() { x } else { 0.0 })
    }
}

impl ColorModel {
    /// The channel values of linear `rgb` (negative values taken as 0): the inverse of
    /// [`Self::to_rgb`] (BT.601 YUV with U/Y and V/Y stored, luminance as `ln(Y + 1e-5)`).
    #[inline]
    pub fn from_rgb(self, rgb: [f32; 3]) -> [f32; 3] {
        let [r, g, b] = rgb.map(|x| if x > 0.0 { x.min(f32::MAX) } else { 0.0 });
        match self {
            ColorModel::Rgb => [r, g, b],
            ColorModel::LogYuv => {
                let y = 0.299 * r + 0.587 * g + 0.114 * b;
                let (u, v) = (0.492 * (b - y), 0.877 * (r - y));
                // Bounded, so that a near-black texel's chroma stays finite (and fits halves).
                let per_y = |x: f32| {
                    if y > 0.0 {
                        ((x - DRR_EPS) / y).clamp(-65504.0, 65504.0)
                    } else {
                        0.0
                    }
                };
                [(y + DRR_EPS).ln(), per_y(u), per_y(v)]
            }
        }
    }
}

impl std::fmt::Display for ColorModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ColorModel::Rgb => "RGB",
            ColorModel::LogYuv => "log-luminance YUV",
        })
    }
}
