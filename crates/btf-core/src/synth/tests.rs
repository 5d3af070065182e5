//! Tests of the capture rig: determinism, tiling, agreement of capture and ground truth,
//! parallax and shadows, the test pattern's labels, and finiteness at the extremes.

use super::*;
use crate::Spherical;
use proptest::prelude::*;

fn deg(p: f32, a: f32) -> Dir {
    Spherical::from_deg(p, a).to_dir()
}

fn mean(img: &[[f32; 3]]) -> f32 {
    img.iter().map(|p| p[0] + p[1] + p[2]).sum::<f32>() / (3 * img.len()) as f32
}

#[test]
fn deterministic_and_seeded() {
    let a = Generator::new(MaterialKind::Leather, 7);
    let b = Generator::new(MaterialKind::Leather, 7);
    let c = Generator::new(MaterialKind::Leather, 8);
    let uv = Vec2::new(0.31, 0.77);
    let (l, v) = (deg(30.0, 40.0), deg(45.0, 200.0));
    assert_eq!(a.value(l, v, uv), b.value(l, v, uv));
    let differs = (0..64).any(|i| {
        let uv = Vec2::new(i as f32 / 64.0, 0.5);
        a.value(l, v, uv) != c.value(l, v, uv)
    });
    assert!(differs);
}

#[test]
fn samples_tile() {
    for kind in MaterialKind::ALL {
        let g = Generator::new(kind, 1);
        let (l, v) = (deg(40.0, 10.0), deg(60.0, 100.0));
        for uv in [Vec2::new(0.1, 0.2), Vec2::new(0.95, 0.05)] {
            let a = g.value(l, v, uv);
            let b = g.value(l, v, uv + Vec2::new(1.0, -2.0));
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-3, "{kind}: {a:?} vs {b:?}");
            }
        }
    }
}

#[test]
fn capture_equals_the_ground_truth_at_measured_directions() {
    let source = SynthSource::new(
        MaterialKind::Fabric,
        3,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        8,
        Encoding::LinearF32,
    )
    .unwrap();
    let btf = capture(&source, &[12]).unwrap();
    let light = btf.light_layout().directions()[12].to_dir();
    for view in [0u32, 40, 80] {
        let v = btf.view_layout().directions()[view as usize].to_dir();
        for (col, row) in [(0u32, 0u32), (3, 5), (7, 7)] {
            let uv = Vec2::new((col as f32 + 0.5) / 8.0, 1.0 - (row as f32 + 0.5) / 8.0);
            let truth = source.generator().pixel(light, v, uv, 8);
            assert_eq!(btf.slice(12).unwrap().texel(view, col, row), truth);
        }
    }
}

#[test]
fn parallax_masking_and_shadows_are_present() {
    let g = Generator::new(MaterialKind::Grass, 1);
    let render = |l: Dir, v: Dir, res: u32| -> Vec<[f32; 3]> {
        let hits = g.view_hits(v, res);
        g.shade_image(l, v, &hits, res)
    };
    let top = render(deg(0.0, 0.0), deg(0.0, 0.0), 32);
    let grazing_light = render(deg(55.0, 0.0), deg(0.0, 0.0), 32);
    // Shadowed pixels only get the ambient term: far darker than lit ones.
    let dark =
        |img: &[[f32; 3]]| img.iter().filter(|p| p[1] < 0.02).count() as f32 / img.len() as f32;
    assert!(
        dark(&grazing_light) > dark(&top) + 0.1,
        "{} vs {}",
        dark(&grazing_light),
        dark(&top)
    );
    // Parallax: a grazing view is not the nadir image.
    let grazing_view = render(deg(0.0, 0.0), deg(55.0, 90.0), 32);
    let changed = top
        .iter()
        .zip(&grazing_view)
        .filter(|(a, b)| (a[1] - b[1]).abs() > 0.05)
        .count();
    assert!(changed > top.len() / 10, "{changed}");
    // Light below the horizon gives black.
    assert!(mean(&render(deg(95.0, 0.0), deg(0.0, 0.0), 8)) == 0.0);
}

#[test]
fn fabric_fibres_are_anisotropic() {
    let point = surface::SurfacePoint {
        roughness_along: 0.1,
        roughness_across: 0.5,
        ..Default::default()
    };
    let rotated = surface::SurfacePoint {
        fibre_angle_rad: std::f32::consts::FRAC_PI_2,
        ..point
    };
    // Off the mirror direction the half vector tilts along x, where the two differ most.
    let (l, v) = (deg(60.0, 0.0).vec(), deg(20.0, 180.0).vec());
    let a = surface::reflected(&point, Vec3::Z, l, v)[0];
    let b = surface::reflected(&rotated, Vec3::Z, l, v)[0];
    assert!((a - b).abs() > 0.1 * a.max(b), "{a} vs {b}");
}

#[test]
fn the_test_patterns_digits_are_the_numbers_decimal_text() {
    for n in [0u32, 7, 10, 99, 100, 6560, u32::MAX] {
        let text: String = std::iter::once('L')
            .chain((0..12).map_while(|k| materials::decimal_digit(n, k)))
            .collect();
        assert_eq!(text, format!("L{n}"));
    }
}

#[test]
fn test_pattern_shows_its_indices() {
    let px = 0.8 / 16.0;
    // Top-left font pixel of 'L' is lit; the pixel right of it is not (L is "100" on top).
    assert_eq!(
        materials::test_label(0.1 + 0.5 * px, 0.9 - 0.5 * px, 3, 4),
        1
    );
    assert_eq!(
        materials::test_label(0.1 + 1.5 * px, 0.9 - 0.5 * px, 3, 4),
        0
    );
    assert_eq!(materials::test_label(0.01, 0.5, 3, 4), -1);
    let source = SynthSource::new(
        MaterialKind::Test,
        0,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        32,
        Encoding::Srgb8,
    )
    .unwrap();
    let g = source.generator();
    let l = deg(30.0, 90.0); // light 10
    let img = |view: u32| {
        let v = Layout::new(LayoutSpec::Utia81).unwrap().directions()[view as usize].to_dir();
        g.shade_image(l, v, &g.view_hits(v, 32), 32)
    };
    // Views 37 and 38 differ in the label, not only in the background.
    let (a, b) = (img(37), img(38));
    let text = |p: &[f32; 3]| p[0] > 0.8 && p[1] > 0.8;
    let differ = a.iter().zip(&b).filter(|(x, y)| text(x) != text(y)).count();
    assert!(differ > 4, "{differ}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn values_are_finite_for_any_direction(
        lx in -1.0f32..1.0, ly in -1.0f32..1.0, lz in -1.0f32..1.0,
        vx in -1.0f32..1.0, vy in -1.0f32..1.0, vz in prop_oneof![-1.0f32..1.0, Just(0.0), Just(1e-7)],
        u in -1e4f32..1e4, v in -1e4f32..1e4, kind in 0usize..4,
    ) {
        let g = Generator::new(MaterialKind::ALL[kind], 2);
        let rgb = g.value(Dir::new(Vec3::new(lx, ly, lz)), Dir::new(Vec3::new(vx, vy, vz)), Vec2::new(u, v));
        for c in rgb {
            prop_assert!(c.is_finite() && c >= 0.0, "{:?}", rgb);
        }
    }
}
