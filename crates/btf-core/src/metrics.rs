//! Image error metrics for the speed/accuracy study: PSNR, SSIM (Wang et al. 2004, Gaussian
//! window) and CIE ΔE2000 (via `palette`), on display-encoded (sRGB) RGB images in `[0, 1]`.
//! (FLIP, NVIDIA's perceptual metric, is a C++ library and lives with the study in atlas-cli.)
//!
//! SSIM follows scikit-image's `structural_similarity(data_range=1, gaussian_weights=True,
//! sigma=1.5, use_sample_covariance=False)` on luminance: an 11 x 11 Gaussian window (radius 5),
//! reflected borders, the mean over the map without its 5-pixel border. Tests compare with values
//! scikit-image 0.26 printed.

use palette::color_difference::Ciede2000;
use palette::{FromColor, Lab, Srgb};

/// An image: `width x height` RGB pixels, rows top-down, display-encoded in `[0, 1]`.
#[derive(Clone, Copy, Debug)]
pub struct ImageRef<'a> {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// Pixels.
    pub pixels: &'a [[f32; 3]],
}

/// PSNR in dB against `reference` (peak 1); identical images give 120 dB instead of infinity.
pub fn psnr_db(reference: ImageRef, test: ImageRef) -> f64 {
    let n = reference.pixels.len().min(test.pixels.len()).max(1) * 3;
    let mse: f64 = reference
        .pixels
        .iter()
        .zip(test.pixels)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] as f64 - b[k] as f64).powi(2)))
        .sum::<f64>()
        / n as f64;
    if mse <= 1e-12 {
        120.0
    } else {
        (10.0 * (1.0 / mse).log10()).min(120.0)
    }
}

fn luminance(p: &[f32; 3]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

/// scipy's "reflect" border: d c b a | a b c d | d c b a.
fn reflect(i: isize, n: isize) -> usize {
    let period = 2 * n;
    let m = i.rem_euclid(period);
    (if m < n { m } else { period - 1 - m }) as usize
}

/// Separable Gaussian blur (sigma 1.5, radius 5) with reflected borders.
fn blur(values: &[f64], w: usize, h: usize) -> Vec<f64> {
    const RADIUS: isize = 5;
    let kernel: Vec<f64> = (-RADIUS..=RADIUS)
        .map(|x| (-(x * x) as f64 / (2.0 * 1.5 * 1.5)).exp())
        .collect();
    let sum: f64 = kernel.iter().sum();
    let kernel: Vec<f64> = kernel.iter().map(|k| k / sum).collect();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (-RADIUS..=RADIUS)
                .map(|d| {
                    kernel[(d + RADIUS) as usize]
                        * values[y * w + reflect(x as isize + d, w as isize)]
                })
                .sum();
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = (-RADIUS..=RADIUS)
                .map(|d| {
                    kernel[(d + RADIUS) as usize] * tmp[reflect(y as isize + d, h as isize) * w + x]
                })
                .sum();
        }
    }
    out
}

/// Mean SSIM of the luminance against `reference`, in `[-1, 1]` (1 for identical images).
/// Images smaller than the window (11 x 11) give 1 when identical and are compared without
/// cropping otherwise; an empty image gives 1, images of different shapes (or with fewer pixels
/// than their size says) give 0.
pub fn ssim(reference: ImageRef, test: ImageRef) -> f64 {
    let (w, h) = (reference.width, reference.height);
    if (w, h) != (test.width, test.height)
        || reference.pixels.len() < w * h
        || test.pixels.len() < w * h
    {
        return 0.0;
    }
    if w == 0 || h == 0 {
        return 1.0;
    }
    let x: Vec<f64> = reference.pixels.iter().map(luminance).collect();
    let y: Vec<f64> = test.pixels.iter().map(luminance).collect();
    let product = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).collect::<Vec<f64>>();
    let (ux, uy) = (blur(&x, w, h), blur(&y, w, h));
    let (uxx, uyy, uxy) = (
        blur(&product(&x, &x), w, h),
        blur(&product(&y, &y), w, h),
        blur(&product(&x, &y), w, h),
    );
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let pad = if w > 10 && h > 10 { 5 } else { 0 };
    let mut total = 0.0;
    let mut count = 0usize;
    for row in pad..h - pad {
        for col in pad..w - pad {
            let i = row * w + col;
            let (vx, vy, vxy) = (
                uxx[i] - ux[i] * ux[i],
                uyy[i] - uy[i] * uy[i],
                uxy[i] - ux[i] * uy[i],
            );
            let s = ((2.0 * ux[i] * uy[i] + c1) * (2.0 * vxy + c2))
                / ((ux[i] * ux[i] + uy[i] * uy[i] + c1) * (vx + vy + c2));
            total += s;
            count += 1;
        }
    }
    if count == 0 {
        1.0
    } else {
        total / count as f64
    }
}

/// CIE ΔE2000 between two display-encoded sRGB colours (D65).
pub fn delta_e2000(a: [f32; 3], b: [f32; 3]) -> f32 {
    let lab = |c: [f32; 3]| {
        Lab::<palette::white_point::D65, f32>::from_color(Srgb::new(c[0], c[1], c[2]).into_linear())
    };
    lab(a).difference(lab(b))
}

/// Mean and 95th percentile of per-pixel ΔE2000 against `reference`.
pub fn delta_e2000_stats(reference: ImageRef, test: ImageRef) -> (f64, f64) {
    let mut d: Vec<f32> = reference
        .pixels
        .iter()
        .zip(test.pixels)
        .map(|(a, b)| delta_e2000(*a, *b))
        .collect();
    if d.is_empty() {
        return (0.0, 0.0);
    }
    let mean = d.iter().map(|&x| x as f64).sum::<f64>() / d.len() as f64;
    d.sort_by(f32::total_cmp);
    let p95 = d[((d.len() - 1) as f64 * 0.95).round() as usize] as f64;
    (mean, p95)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: usize, h: usize, f: impl Fn(usize, usize) -> f64) -> Vec<[f32; 3]> {
        (0..h)
            .flat_map(|i| (0..w).map(move |j| (i, j)))
            .map(|(i, j)| [f(i, j) as f32; 3])
            .collect()
    }

    #[test]
    fn degenerate_shapes_do_not_panic() {
        let px = grey(3, 2, |_, _| 0.5);
        fn img(width: usize, height: usize, pixels: &[[f32; 3]]) -> ImageRef<'_> {
            ImageRef {
                width,
                height,
                pixels,
            }
        }
        assert_eq!(ssim(img(0, 0, &[]), img(0, 0, &[])), 1.0);
        assert_eq!(ssim(img(3, 2, &px), img(2, 3, &px)), 0.0);
        assert_eq!(ssim(img(4, 4, &px), img(4, 4, &px)), 0.0);
        assert_eq!(ssim(img(3, 2, &px), img(3, 2, &px)), 1.0);
        assert_eq!(psnr_db(img(0, 0, &[]), img(0, 0, &[])), 120.0);
        assert_eq!(
            delta_e2000_stats(img(0, 0, &[]), img(0, 0, &[])),
            (0.0, 0.0)
        );
    }

    #[test]
    fn ssim_matches_scikit_image() {
        let (h, w) = (23, 31);
        let a = grey(w, h, |i, j| ((i * 7 + j * 13) % 17) as f64 / 16.0);
        let b = grey(w, h, |i, j| {
            (((i * 7 + j * 13) % 17) as f64 / 16.0
                + 0.1 * (i as f64 * 0.3).sin() * (j as f64 * 0.2).cos())
            .clamp(0.0, 1.0)
        });
        let c = grey(w, h, |i, j| {
            (0.5 * ((i * 7 + j * 13) % 17) as f64 / 16.0 + 0.25).clamp(0.0, 1.0)
        });
        fn img(p: &[[f32; 3]]) -> ImageRef<'_> {
            ImageRef {
                width: 31,
                height: 23,
                pixels: p,
            }
        }
        // scikit-image 0.26: structural_similarity(a, b, data_range=1, gaussian_weights=True,
        // sigma=1.5, use_sample_covariance=False) = 0.9936289301396777 and 0.8014697497194283.
        // (Pixels pass through f32 here, so the last digits differ.)
        assert!((ssim(img(&a), img(&b)) - 0.993_628_930).abs() < 1e-5);
        assert!((ssim(img(&a), img(&c)) - 0.801_469_750).abs() < 1e-5);
        assert!((ssim(img(&a), img(&a)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn delta_e2000_matches_sharma_wu_dalal() {
        // Sharma, Wu and Dalal (2005), "The CIEDE2000 color-difference formula", test pairs 1, 2,
        // 3, 7 and 17, given in Lab.
        let pairs = [
            ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
            ((50.0, 3.1571, -77.2803), (50.0, 0.0, -82.7485), 2.8615),
            ((50.0, 2.8361, -74.0200), (50.0, 0.0, -82.7485), 3.4412),
            ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
            ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
        ];
        for ((l1, a1, b1), (l2, a2, b2), expected) in pairs {
            let d = Lab::<palette::white_point::D65, f64>::new(l1, a1, b1)
                .difference(Lab::new(l2, a2, b2));
            assert!((d - expected).abs() < 1e-4, "{d} vs {expected}");
        }
        assert_eq!(delta_e2000([0.3, 0.5, 0.7], [0.3, 0.5, 0.7]), 0.0);
    }

    #[test]
    fn psnr_reference_values() {
        let a = vec![[0.5f32; 3]; 100];
        let b = vec![[0.6f32; 3]; 100];
        fn img(p: &[[f32; 3]]) -> ImageRef<'_> {
            ImageRef {
                width: 10,
                height: 10,
                pixels: p,
            }
        }
        // MSE 0.01 -> 20 dB.
        assert!((psnr_db(img(&a), img(&b)) - 20.0).abs() < 1e-4);
        assert_eq!(psnr_db(img(&a), img(&a)), 120.0);
    }
}
