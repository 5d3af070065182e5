//! Tests of the layout tables and the interpolation properties.

use super::*;
use proptest::prelude::*;

/// Built once: layouts take ~10-20 ms to build (their lookup grids).
fn all_layouts() -> Vec<Layout> {
    static LAYOUTS: std::sync::OnceLock<Vec<Layout>> = std::sync::OnceLock::new();
    LAYOUTS.get_or_init(build_layouts).clone()
}

fn build_layouts() -> Vec<Layout> {
    [
        LayoutSpec::Utia81,
        LayoutSpec::Ubo151,
        LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
        LayoutSpec::Uniform(UniformGrid {
            azimuth_steps: 32,
            polar_steps: 16,
            max_polar_deg: 90.0,
        }),
        LayoutSpec::Measured {
            directions: vec![
                Spherical::from_deg(0.0, 0.0),
                Spherical::from_deg(40.0, 10.0),
                Spherical::from_deg(40.0, 130.0),
                Spherical::from_deg(40.0, 250.0),
                Spherical::from_deg(70.0, 60.0),
                Spherical::from_deg(70.0, 300.0),
            ],
        },
    ]
    .into_iter()
    .map(|s| Layout::new(s).unwrap())
    .collect()
}

fn methods(layout: &Layout) -> Vec<AngularMethod> {
    let mut m = vec![AngularMethod::Nearest, AngularMethod::Barycentric];
    if matches!(layout.spec(), LayoutSpec::Uniform(_)) {
        m.push(AngularMethod::Bilinear);
    }
    m
}

fn deg(polar: f32, azimuth: f32) -> Dir {
    Spherical::from_deg(polar, azimuth).to_dir()
}

/// Sum over indices of |w_a - w_b|.
fn distance(a: &AngularWeights, b: &AngularWeights) -> f32 {
    let mut d = 0.0;
    for (i, w) in a.iter() {
        d += (w - b.weight_of(i)).abs();
    }
    for (i, w) in b.iter() {
        if a.weight_of(i) == 0.0 {
            d += w;
        }
    }
    d
}

#[test]
fn ring_tables() {
    let utia = Layout::new(LayoutSpec::Utia81).unwrap();
    assert_eq!(utia.len(), 81);
    let ubo = Layout::new(LayoutSpec::Ubo151).unwrap();
    assert_eq!(ubo.len(), 151);
    // Ring 11° of UBO starts at azimuth 15°, ring 52.5° at 7.5°.
    assert!((ubo.directions()[1].azimuth_deg() - 15.0).abs() < 1e-4);
    assert!((ubo.directions()[1].polar_deg() - 11.0).abs() < 1e-4);
    let first_52 = ubo
        .directions()
        .iter()
        .position(|d| (d.polar_deg() - 52.5).abs() < 1e-3)
        .unwrap();
    assert!((ubo.directions()[first_52].azimuth_deg() - 7.5).abs() < 1e-4);
    assert!((ubo.max_polar_rad().to_degrees() - 75.0).abs() < 1e-4);
    let grass = Layout::new(LayoutSpec::Uniform(UniformGrid::THESIS_GRASS)).unwrap();
    assert_eq!(grass.len(), 128);
    // Row j at j * 55 / 8: the last row is 48.125°.
    assert!((grass.max_polar_rad().to_degrees() - 48.125).abs() < 1e-4);
    assert!((grass.directions()[17].polar_deg() - 6.875).abs() < 1e-4);
    assert!((grass.directions()[17].azimuth_deg() - 22.5).abs() < 1e-4);
    // The 16 pole images are one direction.
    assert!((0..16).all(|i| grass.canonical_index(i) == 0));
    assert_eq!(grass.canonical_index(16), 16);
}

#[test]
fn layout_strings_parse_and_print() {
    for s in ["utia", "ubo151", "uniform:16x8:55"] {
        assert_eq!(s.parse::<LayoutSpec>().unwrap().to_string(), s);
    }
    for bad in [
        "",
        "uniform",
        "uniform:16x8",
        "uniform:0x8:55",
        "uniform:16x8:95",
        "uniform:axb:c",
        "utia82",
    ] {
        assert!(bad.parse::<LayoutSpec>().is_err(), "{bad}");
    }
}

#[test]
fn bad_measured_lists_are_refused() {
    let m = |d: Vec<Spherical>| Layout::new(LayoutSpec::Measured { directions: d });
    assert_eq!(m(vec![]).unwrap_err(), LayoutError::Empty);
    assert!(matches!(
        m(vec![Spherical::from_deg(f32::NAN, 0.0)]),
        Err(LayoutError::NonFinite { index: 0 })
    ));
    assert!(matches!(
        m(vec![Spherical::from_deg(100.0, 0.0)]),
        Err(LayoutError::OutsideHemisphere { .. })
    ));
    // Degenerate but valid: one or two directions interpolate as nearest.
    let one = m(vec![Spherical::from_deg(10.0, 0.0)]).unwrap();
    assert_eq!(
        one.weights(deg(60.0, 200.0), AngularMethod::Barycentric)
            .unwrap(),
        AngularWeights::single(0)
    );
    let two = m(vec![
        Spherical::from_deg(10.0, 0.0),
        Spherical::from_deg(50.0, 0.0),
    ])
    .unwrap();
    assert_eq!(two.interpolated(deg(45.0, 0.0)), AngularWeights::single(1));
    assert!(matches!(
        two.weights(deg(0.0, 0.0), AngularMethod::Bilinear),
        Err(LayoutError::BilinearNeedsGrid(_))
    ));
}

/// Thesis section 5.3: the view at polar 27°, azimuth 110° blends (15°, 120°), (30°, 90°) and
/// (30°, 120°), which are UTIA indices 3, 10 and 11.
#[test]
fn thesis_worked_example() {
    let utia = Layout::new(LayoutSpec::Utia81).unwrap();
    let w = utia
        .weights(deg(27.0, 110.0), AngularMethod::Barycentric)
        .unwrap();
    let mut indices: Vec<u32> = w.iter().map(|(i, _)| i).collect();
    indices.sort();
    assert_eq!(indices, vec![3, 10, 11], "{w:?}");
    // The nearest of the three is (30°, 120°).
    assert_eq!(utia.nearest(deg(27.0, 110.0)), 11);
}

#[test]
fn triangulations_cover_the_measured_region() {
    for layout in all_layouts() {
        let t = layout.triangulation();
        assert!(!t.triangles.is_empty(), "{:?}", layout.spec());
        // Every triangle has positive area and is listed in the cell of its centroid.
        for (k, tri) in t.triangles.iter().enumerate() {
            let c = tri
                .vertices
                .iter()
                .map(|&v| layout.vector(v))
                .sum::<Vec3>()
                .normalize();
            let cell = super::triangulation::locate_cell(c) as usize;
            let list =
                &t.cell_triangles[t.cell_start[cell] as usize..t.cell_start[cell + 1] as usize];
            assert!(list.contains(&(k as u32)));
            let bary = tri.dual.map(|r| r.dot(c));
            assert!(bary.iter().all(|b| *b > 0.0), "{bary:?}");
        }
    }
}

#[test]
fn pole_does_not_depend_on_azimuth() {
    for layout in all_layouts() {
        for method in methods(&layout) {
            let reference = layout.weights(deg(0.0, 0.0), method).unwrap();
            for az in [0.0, 37.0, 90.0, 359.9999] {
                let w = layout
                    .weights(
                        Spherical {
                            polar_rad: 0.0,
                            azimuth_rad: f32::to_radians(az),
                        }
                        .to_dir(),
                        method,
                    )
                    .unwrap();
                assert!(
                    distance(&w, &reference) < 1e-5,
                    "{:?} {method:?} az {az}: {w:?} vs {reference:?}",
                    layout.spec()
                );
            }
        }
    }
}

#[test]
fn grazing_and_below_horizon_clamp_to_the_last_ring() {
    let utia = Layout::new(LayoutSpec::Utia81).unwrap();
    for polar in [75.0, 80.0, 89.999, 90.0, 120.0, 179.0] {
        let w = utia.interpolated(deg(polar, 7.5));
        let sum: f32 = w.iter().map(|(_, w)| w).sum();
        assert!((sum - 1.0).abs() < 1e-5);
        // Between indices 57 (75°, 0°) and 58 (75°, 15°).
        assert!(w.iter().all(|(i, _)| i == 57 || i == 58), "{polar}: {w:?}");
    }
    // Straight down has no azimuth: the horizon policy picks the tangent, index 57.
    assert_eq!(
        utia.interpolated(Dir::new(-Vec3::Z)),
        AngularWeights::single(57)
    );
    // Fade: 1 at the last ring, 0 at and below the horizon, smooth in between.
    assert_eq!(utia.horizon_fade(deg(75.0, 0.0)), 1.0);
    assert!((utia.horizon_fade(deg(82.5, 0.0)) - 0.5).abs() < 1e-4);
    assert_eq!(utia.horizon_fade(deg(90.0, 0.0)), 0.0);
    assert_eq!(utia.horizon_fade(deg(135.0, 0.0)), 0.0);
}

#[test]
fn measured_directions_find_their_index() {
    for layout in all_layouts() {
        for (i, d) in layout.directions().iter().enumerate() {
            let canonical = layout.canonical_index(i as u32);
            let found = layout.find(*d, 0.01).unwrap();
            assert_eq!(layout.canonical_index(found), canonical);
        }
    }
}

fn query() -> impl Strategy<Value = Dir> {
    let polar = prop_oneof![
        0.0f32..180.0,
        Just(0.0),
        Just(75.0),
        Just(89.9999),
        Just(90.0),
        Just(1e-6),
        74.0f32..91.0
    ];
    let azimuth = prop_oneof![
        0.0f32..360.0,
        Just(359.9999),
        Just(-1e-9),
        Just(360.0),
        Just(1e6)
    ];
    (polar, azimuth).prop_map(|(p, a)| deg(p, a))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn weights_are_a_partition_of_unity(d in query()) {
        for layout in all_layouts() {
            for method in methods(&layout) {
                let w = layout.weights(d, method).unwrap();
                prop_assert!(!w.is_empty());
                let mut sum = 0.0;
                for (i, x) in w.iter() {
                    prop_assert!((i as usize) < layout.len());
                    prop_assert!(x.is_finite() && x >= 0.0, "{:?} {:?}", method, w);
                    sum += x;
                }
                prop_assert!((sum - 1.0).abs() < 1e-5, "{:?} {:?} sum {}", layout.spec(), method, sum);
                let fade = layout.horizon_fade(d);
                prop_assert!((0.0..=1.0).contains(&fade));
            }
        }
    }

    #[test]
    fn measured_directions_get_all_the_weight(k in 0usize..1000) {
        for layout in all_layouts() {
            let i = (k % layout.len()) as u32;
            let d = layout.directions()[i as usize].to_dir();
            let canonical = layout.canonical_index(i);
            for method in methods(&layout) {
                let w = layout.weights(d, method).unwrap();
                prop_assert!((w.weight_of(canonical) - 1.0).abs() < 1e-5, "{:?} {:?} at {}: {:?}", layout.spec(), method, i, w);
            }
        }
    }

    /// A move of 1e-5 rad changes the weights by under 0.01 in L1, including across azimuth
    /// 0/360 and across triangle edges. (Bilinear weights change fastest near the pole, by about
    /// move / (sin(polar) · azimuth step); a jump of any size would fail regardless.)
    #[test]
    fn interpolated_weights_are_continuous(d in query(), dx in -1.0f32..1.0, dy in -1.0f32..1.0) {
        let nudge = Vec3::new(dx, dy, 0.3).normalize() * 1e-5;
        let e = Dir::new(d.vec() + nudge);
        for layout in all_layouts() {
            for method in methods(&layout) {
                if method == AngularMethod::Nearest {
                    continue;
                }
                let (a, b) = (layout.weights(d, method).unwrap(), layout.weights(e, method).unwrap());
                // Straight down has no azimuth: the clamp picks the tangent, a documented jump.
                if d.vec().z < -0.999 {
                    continue;
                }
                prop_assert!(distance(&a, &b) < 0.01, "{:?} {:?} {:?} -> {:?}: {:?} vs {:?}", layout.spec(), method, d.spherical(), e.spherical(), a, b);
            }
        }
    }

    #[test]
    fn nearest_is_the_closest_direction(d in query()) {
        for layout in all_layouts() {
            let n = layout.nearest(d);
            // The walk finds exactly what scanning every direction finds.
            prop_assert_eq!(n, layout.nearest_by_scan(d), "{:?} at {:?}", layout.spec(), d.spherical());
            let p = d.clamped_to_hemisphere().vec();
            let best = (0..layout.len() as u32).map(|i| layout.vector(i).dot(p)).fold(f32::MIN, f32::max);
            prop_assert!((layout.vector(n).dot(p) - best).abs() < 1e-6);
            prop_assert_eq!(layout.canonical_index(n), n);
        }
    }
}

#[test]
fn continuity_across_azimuth_wrap_and_edges() {
    for layout in all_layouts() {
        for method in methods(&layout) {
            if method == AngularMethod::Nearest {
                continue;
            }
            for polar in [5.0, 22.0, 37.0, 52.0, 74.0, 80.0] {
                let a = layout.weights(deg(polar, 359.9999), method).unwrap();
                let b = layout.weights(deg(polar, 0.0), method).unwrap();
                assert!(
                    distance(&a, &b) < 1e-3,
                    "{:?} {method:?} polar {polar}: {a:?} vs {b:?}",
                    layout.spec()
                );
            }
            // Walk along a ring and across rings in tiny steps: no jumps anywhere.
            let mut last = layout.weights(deg(0.0, 0.0), method).unwrap();
            for k in 1..=20_000 {
                let t = k as f32 / 20_000.0;
                let w = layout.weights(deg(85.0 * t, 720.0 * t), method).unwrap();
                assert!(
                    distance(&w, &last) < 0.05,
                    "{:?} {method:?} step {k}: {last:?} -> {w:?}",
                    layout.spec()
                );
                last = w;
            }
        }
    }
}

#[test]
fn nearest_walk_equals_the_scan_on_a_dense_sweep() {
    for layout in all_layouts() {
        for i in 0..=180 {
            for j in 0..360 {
                let d = deg(i as f32 * 0.55, j as f32 + 0.37 * i as f32);
                assert_eq!(
                    layout.nearest(d),
                    layout.nearest_by_scan(d),
                    "{:?} at {:?}",
                    layout.spec(),
                    d.spherical()
                );
            }
        }
    }
}

#[test]
fn a_shared_layout_is_built_once_while_held_and_freed_after() {
    // A spec no other test uses, so the shared list holds it only here.
    let spec = LayoutSpec::Uniform(UniformGrid {
        polar_steps: 5,
        azimuth_steps: 7,
        max_polar_deg: 77.0,
    });
    let a = Layout::shared(&spec).unwrap();
    let b = Layout::shared(&spec).unwrap();
    assert!(Arc::ptr_eq(&a, &b), "an equal spec shares the tables");
    assert_eq!(*a, Layout::new(spec.clone()).unwrap());
    let other = Layout::shared(&LayoutSpec::Utia81).unwrap();
    assert!(!Arc::ptr_eq(&a, &other));
    let weak = Arc::downgrade(&a);
    drop((a, b));
    assert!(
        weak.upgrade().is_none(),
        "nothing keeps a layout no one holds"
    );
    let empty = LayoutSpec::Measured { directions: vec![] };
    assert!(
        Layout::shared(&empty).is_err(),
        "an invalid spec fails as Layout::new does"
    );
}
