//! The environment rows: a flat patch of a synthetic material (the floor: normal +y, tangent +x)
//! under the built-in sky, seen from fixed view directions of the capture, against a ground
//! truth the generator renders directly: its exact images for a dense quadrature of 1 024 light
//! directions (`DENSE`), each weighted by btf-core's environment energy. Against it: the measured
//! BTF's own quadrature over its 81 light slices (the Voronoi cells' `Ω / π` weights the renderer
//! uses, and the cosine-corrected ones for comparison), the factorised material (rank 16) in
//! exact mode, progressive mode after 1, 4, 16 and 64 frames (one direction per pixel per frame)
//! and fitted mode (the sun as a light, a quadratic for the rest), in the sRGB factor space and,
//! for exact and fitted mode, the linear one. All on the CPU twins, so the figures are the
//! GPU's to 1/255 (tests/integration/gpu_cpu.rs).

use btf_core::environment::{
    Environment, EnvironmentFit, EnvironmentLight, EnvironmentMode, FitInFrame, Quadrature, energy,
};
use btf_core::factor::{CompressOptions, FactorSpace, FactorisedBtf, compress};
use btf_core::frame::TangentFrame;
use btf_core::layout::{AngularWeights, Layout, LayoutSpec, UniformGrid};
use btf_core::metrics::{ImageRef, delta_e2000_stats, psnr_db};
use btf_core::sampler::{AngularMode, SampleOptions};
use btf_core::synth::{MaterialKind, SynthSource, capture};
use btf_core::tonemap::ToneMap;
use btf_core::{Btf, Encoding, SpatialFilter, Spherical};
use glam::{Vec2, Vec3};

/// The ground truth's light directions: 64 azimuths x 16 rings to 88°.
pub const DENSE: UniformGrid = UniformGrid {
    azimuth_steps: 64,
    polar_steps: 16,
    max_polar_deg: 88.0,
};

/// One row: a method's image against the ground truth.
#[derive(Clone, Debug)]
pub struct EnvRow {
    /// Material.
    pub material: MaterialKind,
    /// Image size.
    pub size: u32,
    /// The view's polar angle, degrees.
    pub view_polar_deg: f32,
    /// What made the image.
    pub method: String,
    /// Mean ΔE2000 against the ground truth (display images).
    pub delta_e: f64,
    /// 95th percentile.
    pub delta_e_p95: f64,
    /// PSNR, dB.
    pub psnr_db: f64,
}

/// Linear RGB per texel, rows from the top.
type Image = Vec<Vec3>;

fn display(image: &Image) -> Vec<[f32; 3]> {
    image
        .iter()
        .map(|c| ToneMap::None.apply(c.to_array(), 1.0))
        .collect()
}

fn image_ref(pixels: &[[f32; 3]], size: u32) -> ImageRef<'_> {
    ImageRef {
        width: size as usize,
        height: size as usize,
        pixels,
    }
}

/// The texel centre of `(column, row_from_top)` in BTF uv (bottom-left origin).
fn centre(column: u32, row: u32, size: u32) -> Vec2 {
    Vec2::new(
        (column as f32 + 0.5) / size as f32,
        1.0 - (row as f32 + 0.5) / size as f32,
    )
}

/// The rows of `materials` at `size` (`dense` light directions for the truth).
pub fn rows(
    materials: &[MaterialKind],
    size: u32,
    dense: UniformGrid,
    progress: &dyn Fn(),
) -> anyhow::Result<Vec<EnvRow>> {
    let sky = Environment::sky();
    let light = EnvironmentLight::default();
    let floor = TangentFrame::from_normal_tangent(Vec3::Y, Vec3::X, 1.0);
    let texel_sr = sky.texel_solid_angle_sr();
    let dense_layout = Layout::new(LayoutSpec::Uniform(dense))?;
    let dense_q = Quadrature::voronoi(&dense_layout);
    let fit = EnvironmentFit::of(&sky).in_frame(&floor, light.rotation_deg, light.intensity);
    let mut out = Vec::new();
    for &material in materials {
        let source = SynthSource::new(
            material,
            1,
            LayoutSpec::Utia81,
            LayoutSpec::Utia81,
            size,
            Encoding::Srgb8,
        )?;
        let btf = capture(&source, &(0..81).collect::<Vec<u32>>())?;
        progress();
        let factors = compress(
            &btf,
            &CompressOptions {
                rank: 16,
                ..CompressOptions::default()
            },
            &|| {},
        )?;
        let linear = compress(
            &btf,
            &CompressOptions {
                rank: 16,
                space: Some(FactorSpace::Linear),
                ..CompressOptions::default()
            },
            &|| {},
        )?;
        progress();
        let q = Quadrature::voronoi(btf.light_layout());
        let corrected = q.cosine_corrected();
        for view_polar_deg in [0.0f32, 60.0] {
            let view = btf
                .view_layout()
                .find(Spherical::from_deg(view_polar_deg, 0.0), 0.5)
                .ok_or_else(|| anyhow::anyhow!("no view at polar {view_polar_deg}°"))?;
            let view_dir = btf.view_layout().vector(view);
            let truth = ground_truth(&source, &sky, &light, &floor, &dense_q, view_dir, size);
            progress();
            let mut row = |method: String, image: &Image| {
                let (t, i) = (display(&truth), display(image));
                let (t, i) = (image_ref(&t, size), image_ref(&i, size));
                let (delta_e, delta_e_p95) = delta_e2000_stats(t, i);
                out.push(EnvRow {
                    material,
                    size,
                    view_polar_deg,
                    method,
                    delta_e,
                    delta_e_p95,
                    psnr_db: psnr_db(t, i),
                });
            };
            let energies = |q: &Quadrature| -> Vec<Vec3> {
                (0..q.len())
                    .map(|i| energy(&sky, &light, q, &floor, i, texel_sr))
                    .collect()
            };
            let e = energies(&q);
            row(
                "image, 81 directions".into(),
                &image_sum(&btf, view, &e, size),
            );
            row(
                "image, 81 directions, cosine-corrected weights".into(),
                &image_sum(&btf, view, &energies(&corrected), size),
            );
            let order = q.progressive_order();
            let exact = factorised(&factors, view, &e, &order, EnvironmentMode::Exact, 1, size);
            row("factorised rank 16, exact".into(), &exact);
            for frames in [1, 4, 16, 64] {
                let mode = EnvironmentMode::Progressive { per_frame: 1 };
                let image = factorised(&factors, view, &e, &order, mode, frames, size);
                row(
                    format!("factorised rank 16, progressive 1/frame, {frames} frames"),
                    &image,
                );
            }
            row(
                "factorised rank 16, fitted".into(),
                &fitted(&factors, &q, view, &fit, size),
            );
            let exact = factorised(&linear, view, &e, &order, EnvironmentMode::Exact, 1, size);
            row("factorised rank 16 linear space, exact".into(), &exact);
            row(
                "factorised rank 16 linear space, fitted".into(),
                &fitted(&linear, &q, view, &fit, size),
            );
            progress();
        }
    }
    Ok(out)
}

/// The generator's exact images for every direction of `dense`, weighted by their energies.
fn ground_truth(
    source: &SynthSource,
    sky: &Environment,
    light: &EnvironmentLight,
    floor: &TangentFrame,
    dense: &Quadrature,
    view: Vec3,
    size: u32,
) -> Image {
    let generator = source.generator();
    let view = btf_core::Dir::new(view);
    let hits = generator.view_hits(view, size);
    let texel_sr = sky.texel_solid_angle_sr();
    let mut sum = vec![Vec3::ZERO; (size * size) as usize];
    for (i, d) in dense.directions.iter().enumerate() {
        let e = energy(sky, light, dense, floor, i, texel_sr);
        if e == Vec3::ZERO {
            continue;
        }
        let image = generator.shade_image(btf_core::Dir::new(*d), view, &hits, size);
        for (s, c) in sum.iter_mut().zip(image) {
            *s += e * Vec3::from(c);
        }
    }
    sum
}

/// `Σ_i E_i B(x, l_i, v)` over the captured slices at view `view`, texel by texel.
fn image_sum(btf: &Btf, view: u32, energies: &[Vec3], size: u32) -> Image {
    let mut sum = vec![Vec3::ZERO; (size * size) as usize];
    for (i, e) in energies.iter().enumerate() {
        let slice = btf.slice(i as u32).expect("captured");
        for row in 0..size {
            for column in 0..size {
                let uv = centre(column, row, size);
                let b = btf_core::sampler::fetch(slice, view, uv, SpatialFilter::Nearest);
                sum[(row * size + column) as usize] += *e * Vec3::from(b);
            }
        }
    }
    sum
}

/// The factorised material's environment sum (`sample_environment`) at every texel: exact mode,
/// or the mean of `frames` progressive frames, each texel starting at its own offset.
fn factorised(
    factors: &FactorisedBtf,
    view: u32,
    energies: &[Vec3],
    order: &[u32],
    mode: EnvironmentMode,
    frames: u32,
    size: u32,
) -> Image {
    let n = order.len() as u32;
    let weights = AngularWeights::single(view);
    let mut image = Vec::with_capacity((size * size) as usize);
    for row in 0..size {
        for column in 0..size {
            let uv = centre(column, row, size);
            let mut mean = Vec3::ZERO;
            for frame in 0..frames {
                let (slots, scale) = mode.slots(n, frame, (column, row));
                let lights: Vec<(u32, Vec3)> = slots
                    .iter()
                    .map(|&k| {
                        let i = order[k as usize];
                        (i, energies[i as usize])
                    })
                    .collect();
                let value =
                    factors.sample_environment(uv, &weights, 1.0, &lights, SpatialFilter::Nearest);
                mean += Vec3::from(value) * scale;
            }
            image.push(mean / frames as f32);
        }
    }
    image
}

/// The fitted mode at every texel: the sun through interpolated light taps
/// (`FactorisedBtf::sample`) and the quadratic against the moments (`sample_fitted`).
fn fitted(
    factors: &FactorisedBtf,
    q: &Quadrature,
    view: u32,
    fit: &FitInFrame,
    size: u32,
) -> Image {
    let moments = factors.environment_moments(q).expect("one global basis");
    // Nearest views: the view's own moments.
    let row = btf_core::environment::MOMENTS * factors.rank() as usize;
    let at_view = &moments[view as usize * row..][..row];
    let options = SampleOptions {
        view: AngularMode::Nearest,
        light: AngularMode::Interpolated,
        spatial: SpatialFilter::Nearest,
        ..SampleOptions::default()
    };
    let (sun_dir, sun) = fit.sun;
    let (sun_dir, view_dir) = (
        btf_core::Dir::new(sun_dir),
        btf_core::Dir::new(factors.view_layout().vector(view)),
    );
    let mut image = Vec::with_capacity((size * size) as usize);
    for row in 0..size {
        for column in 0..size {
            let uv = centre(column, row, size);
            let direct = Vec3::from(factors.sample(uv, sun_dir, view_dir, &options)) * sun;
            let dome = factors
                .sample_fitted(uv, at_view, 1.0, &fit.quadratic, q, SpatialFilter::Nearest)
                .expect("one global basis");
            image.push(direct + Vec3::from(dome));
        }
    }
    image
}

/// The README section and the CSV.
pub fn report(rows: &[EnvRow], command: &str, machine: &str) -> (String, String) {
    let mut md = String::from(
        "# The BTF under an environment against a ground truth\n\n\
         A flat patch (the floor) under the built-in sky, seen from a view of the capture \
         (UTIA 81 x 81, 8-bit sRGB). The ground truth is the generator's own exact images for \
         a dense quadrature of 64 x 16 light directions to 88°, each weighted by its energy \
         (btf_core::environment::energy): what the measured BTF would give with light from \
         everywhere, so the first row is the measured BTF's quadrature error. Display images \
         (no tone map), ΔE2000 mean and 95th percentile, PSNR. CPU twins (the GPU's to 1/255).\n\n",
    );
    md += &format!("Command: `{command}`. Machine: {machine}.\n\n");
    md += "| material | size | view polar | method | ΔE2000 | p95 | PSNR dB |\n";
    md += "|---|---:|---:|---|---:|---:|---:|\n";
    let mut csv =
        String::from("material,size,view_polar_deg,method,delta_e2000,delta_e2000_p95,psnr_db\n");
    for r in rows {
        md += &format!(
            "| {} | {} | {}° | {} | {:.3} | {:.3} | {:.2} |\n",
            r.material, r.size, r.view_polar_deg, r.method, r.delta_e, r.delta_e_p95, r.psnr_db
        );
        csv += &format!(
            "{},{},{},\"{}\",{:.5},{:.5},{:.4}\n",
            r.material, r.size, r.view_polar_deg, r.method, r.delta_e, r.delta_e_p95, r.psnr_db
        );
    }
    (md, csv)
}
