//! A Bonn DFMF file with UBO2014's real dimensions, made by the project's own tools (shared by
//! the `dfmf_real_size` and `frame_time` benchmarks; never committed): synthetic fabric captured
//! on UBO2014's 151 x 151 directions at `CAPTURE_SIZE`², factorised per channel in log-luminance
//! YUV (the distributed files' colour model) to `RANKS` terms, its spatial maps resampled to
//! 400², written as half floats.

use btf_core::dfmf::ColorModel;
use btf_core::factor::{CompressOptions, FactorisedBtf, compress_per_channel};
use btf_core::layout::LayoutSpec;
use btf_core::synth::{MaterialKind, SynthSource, capture};

/// UBO2014's image size.
pub const SIZE: u32 = 400;
/// The size the synthetic rig captures at (the factors are resampled to [`SIZE`]).
pub const CAPTURE_SIZE: u32 = 50;
/// Components per channel (Y, U, V): luminance carries the detail, as in the distributed files.
pub const RANKS: [u32; 3] = [32, 16, 16];

/// The factors of the UBO2014-shaped material.
pub fn factors() -> FactorisedBtf {
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        LayoutSpec::Ubo151,
        LayoutSpec::Ubo151,
        CAPTURE_SIZE,
        btf_core::Encoding::LinearF16,
    )
    .expect("synthetic fabric")
    .with_rays_per_pixel_side(1);
    let all: Vec<u32> = (0..151).collect();
    let btf = capture(&source, &all).expect("capture");
    compress_per_channel(
        &btf,
        ColorModel::LogYuv,
        RANKS,
        &CompressOptions::default(),
        &|| {},
    )
    .expect("per-channel factorisation")
    .resampled(SIZE, SIZE)
    .expect("resample")
}
