//! Bonn University's factorised BTF files (`.btf`, signature `!DFMF08FC`), the distribution
//! format of the UBO2014 database: a header with the view and light directions (radians), then
//! per colour channel a truncated SVD of the (light, view) x pixel matrix, `U` (one row of
//! components per (light, view) pair) and `S·Vᵀ` (one row per pixel), in half, single or double
//! floats, and a colour model (0 = RGB, 11 = log-luminance YUV).
//!
//! The layout follows the reference loader shipped with the `btf-extractor` Python package
//! (`btf.hh`): all integers little-endian `u32`, a 264-byte common header whose `Size` counts the
//! header bytes including the version-dependent fields, every view storing the full light list,
//! pair index `view * lights + light`, pixel index `y * width + x` with `y` counted from the
//! **bottom** (the loader flips rows to a top-left origin after reading), and nothing after the
//! last matrix. This module reads it (every length checked against the file before anything is
//! allocated) and writes it; [`import`] reads a file as its own factors (a
//! [`FactorisedBtf`] with per-channel terms) without expanding it.

use crate::direction::Spherical;
use crate::error::{BtfError, Problem};
pub use crate::factor::color_model::{ColorModel, DRR_EPS};
use crate::factor::{ChannelTerms, FactorSpace, FactorisedBtf, MAX_RANK, Terms};
use crate::layout::LayoutSpec;
use crate::material::{Encoding, MaterialInfo};
use half::f16;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

const SIGNATURE: &[u8] = b"!DFMF08FC";
const COMMON_HEADER_BYTES: u32 = 4 + 4 + 3 * 80 + 4 + 12;
const MAX_DIRECTIONS: u32 = 100_000;
const MAX_COMPONENTS: u32 = 65_536;
const MAX_TEXT: u32 = 1 << 24;
/// A colour model's number in a DFMF file.
fn model_code(model: ColorModel) -> u32 {
    match model {
        ColorModel::Rgb => 0,
        ColorModel::LogYuv => 11,
    }
}

/// The precision of the stored matrices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    /// IEEE half.
    F16,
    /// IEEE single.
    F32,
    /// IEEE double.
    F64,
}

impl Scalar {
    fn size(self) -> u8 {
        match self {
            Scalar::F16 => 2,
            Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

/// The descriptive part of the header.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct DfmfHeader {
    /// Header version (1 to 4; this writer writes 4).
    pub version: u32,
    /// Free text, at most 80 bytes.
    pub measurement_setup: String,
    /// Free text, at most 80 bytes.
    pub image_sensor: String,
    /// Free text, at most 80 bytes.
    pub light_source: String,
    /// Pixels per millimetre.
    pub ppmm: f32,
    /// Reference RGB of the light.
    pub rgb: [f32; 3],
    /// The cosine flag (version 2 and later).
    pub cosine_flag: u32,
    /// XML metadata (version 3 and later).
    pub xml: String,
    /// Channel names (version 4 and later; "R", "G", "B" before).
    pub channel_names: Vec<String>,
}

/// One colour channel's factors.
#[derive(Clone, Debug, PartialEq)]
pub struct DfmfChannel {
    /// The singular values (informational: `sxv` already includes them).
    pub singular_values: Vec<f64>,
    /// `[view * lights + light][component]`.
    pub u: Vec<f32>,
    /// `[y_from_bottom * width + x][component]`, as in the file.
    pub sxv: Vec<f32>,
}

impl DfmfChannel {
    /// Components of this channel.
    pub fn components(&self) -> usize {
        self.singular_values.len()
    }
}

/// A DFMF file in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Dfmf {
    /// Where it was read from (used in error messages and as the material name).
    pub path: PathBuf,
    /// Header text and flags.
    pub header: DfmfHeader,
    /// View directions, in storage order.
    pub views: Vec<Spherical>,
    /// Light directions, in storage order.
    pub lights: Vec<Spherical>,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Rotation matrices (present with the `R` flag).
    pub rotations: Option<Vec<[f32; 9]>>,
    /// The colour model.
    pub color_model: ColorModel,
    /// Colour mean (stored, unused by decoding, as in the reference loader).
    pub color_mean: [f32; 3],
    /// Colour transform (stored, unused by decoding, as in the reference loader).
    pub color_transform: [f32; 9],
    /// Precision of the matrices on disk.
    pub scalar: Scalar,
    /// The three channels.
    pub channels: Vec<DfmfChannel>,
}

/// A reader that knows its file (named in errors) and how many bytes are left.
struct Input<'a> {
    path: PathBuf,
    reader: Box<dyn Read + 'a>,
    left: u64,
}

impl<'a> Input<'a> {
    fn file(path: &Path) -> Result<Input<'static>, BtfError> {
        let file = std::fs::File::open(path).map_err(|e| BtfError::io(path, e))?;
        let left = file.metadata().map_err(|e| BtfError::io(path, e))?.len();
        Ok(Input {
            path: path.to_path_buf(),
            reader: Box::new(BufReader::new(file)),
            left,
        })
    }

    /// A file's bytes already in memory (a browser's download or drop), named `path`.
    fn memory(path: &Path, bytes: &'a [u8]) -> Input<'a> {
        Input {
            path: path.to_path_buf(),
            reader: Box::new(bytes),
            left: bytes.len() as u64,
        }
    }

    fn bad(&self, message: impl Into<String>) -> BtfError {
        BtfError::bad(&self.path, Problem::Dfmf(message.into()))
    }

    /// Fails unless `n` more bytes are left for `what`: checked before anything is allocated.
    fn need(&self, n: u64, what: &str) -> Result<(), BtfError> {
        if n > self.left {
            return Err(self.bad(format!(
                "{what} needs {n} bytes, only {} are left (truncated file?)",
                self.left
            )));
        }
        Ok(())
    }

    fn bytes(&mut self, n: u64, what: &str) -> Result<Vec<u8>, BtfError> {
        self.need(n, what)?;
        let mut buf = vec![0; n as usize];
        self.reader
            .read_exact(&mut buf)
            .map_err(|e| BtfError::io(&self.path, e))?;
        self.left -= n;
        Ok(buf)
    }

    fn u8(&mut self, what: &str) -> Result<u8, BtfError> {
        Ok(self.bytes(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32, BtfError> {
        let b = self.bytes(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f32s<const N: usize>(&mut self, what: &str) -> Result<[f32; N], BtfError> {
        let b = self.bytes(4 * N as u64, what)?;
        Ok(std::array::from_fn(|i| {
            f32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
        }))
    }

    fn counted(&mut self, max: u32, what: &str) -> Result<u32, BtfError> {
        let n = self.u32(what)?;
        if n > max {
            return Err(self.bad(format!("{what} is {n}, more than the {max} accepted")));
        }
        Ok(n)
    }

    fn text(&mut self, len: u64, what: &str) -> Result<String, BtfError> {
        let b = self.bytes(len, what)?;
        let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
        Ok(String::from_utf8_lossy(&b[..end]).into_owned())
    }

    fn direction(&mut self, what: &str) -> Result<Spherical, BtfError> {
        let [polar_rad, azimuth_rad] = self.f32s::<2>(what)?;
        if !polar_rad.is_finite() || !azimuth_rad.is_finite() {
            return Err(self.bad(format!("{what} is not finite")));
        }
        Ok(Spherical {
            polar_rad,
            azimuth_rad,
        })
    }

    /// `count` scalars of `scalar` as f32, refusing non-finite values.
    fn scalars(&mut self, scalar: Scalar, count: u64, what: &str) -> Result<Vec<f32>, BtfError> {
        self.need(count.saturating_mul(scalar.size() as u64), what)?;
        let mut values = Vec::new();
        values
            .try_reserve_exact(count as usize)
            .map_err(|_| self.bad(format!("{what}: {count} values do not fit in memory")))?;
        self.scalars_each(scalar, count, what, |_, v| values.push(v))?;
        Ok(values)
    }

    /// Reads `count` scalars of `scalar` a block at a time, handing each (index, value as f32) to
    /// `each`; refuses non-finite values. Memory: one block, whatever `count`.
    fn scalars_each(
        &mut self,
        scalar: Scalar,
        count: u64,
        what: &str,
        mut each: impl FnMut(usize, f32),
    ) -> Result<(), BtfError> {
        const BLOCK_VALUES: u64 = 1 << 16;
        let size = scalar.size() as u64;
        self.need(count.saturating_mul(size), what)?;
        let mut done = 0u64;
        while done < count {
            let n = (count - done).min(BLOCK_VALUES);
            let bytes = self.bytes(n * size, what)?;
            for (i, b) in bytes.chunks_exact(size as usize).enumerate() {
                let v = match scalar {
                    Scalar::F16 => f16::from_le_bytes([b[0], b[1]]).to_f32(),
                    Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                    Scalar::F64 => {
                        f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32
                    }
                };
                let index = (done as usize) + i;
                if !v.is_finite() {
                    return Err(self.bad(format!(
                        "{what}: value {index} is not finite (or beyond f32)"
                    )));
                }
                each(index, v);
            }
            done += n;
        }
        Ok(())
    }
}

/// Everything of a DFMF file but its matrices.
struct Head {
    header: DfmfHeader,
    views: Vec<Spherical>,
    lights: Vec<Spherical>,
    width: u32,
    height: u32,
    rotations: Option<Vec<[f32; 9]>>,
    color_model: ColorModel,
    color_mean: [f32; 3],
    color_transform: [f32; 9],
}

/// Reads `path`'s header, then for each channel its matrix header and `channel(input, head,
/// channel index, scalar, components)`, which must read the channel's singular values, `U` and
/// `S·V` (`components`, `pairs x components` and `pixels x components` scalars); checks that
/// nothing follows.
fn parse<'a>(
    mut input: Input<'a>,
    mut channel: impl FnMut(&mut Input<'a>, &Head, usize, Scalar, u64) -> Result<(), BtfError>,
) -> Result<(Head, Scalar), BtfError> {
    let (header, rotations_included) = parse_header(&mut input)?;
    let (views, lights) = parse_directions(&mut input)?;
    let width = input.u32("the width")?;
    let height = input.u32("the height")?;
    let max = crate::material::MAX_IMAGE_SIZE;
    if !(1..=max).contains(&width) || !(1..=max).contains(&height) {
        return Err(BtfError::bad(
            &input.path,
            Problem::AbsurdDimensions { width, height },
        ));
    }
    let rotations = if rotations_included {
        let n = input.counted(MAX_DIRECTIONS, "the rotation count")?;
        Some(
            (0..n)
                .map(|_| input.f32s::<9>("a rotation"))
                .collect::<Result<Vec<_>, _>>()?,
        )
    } else {
        None
    };
    let _components = input.u32("the component count")?;
    let color_model = match input.u32("the colour model")? {
        0 => ColorModel::Rgb,
        11 => ColorModel::LogYuv,
        other => {
            return Err(input.bad(format!(
                "colour model {other} is not supported (0 = RGB, 11 = log-luminance YUV)"
            )));
        }
    };
    let color_mean = input.f32s::<3>("the colour mean")?;
    let color_transform = input.f32s::<9>("the colour transform")?;
    let (pairs, pixels) = (
        views.len() as u64 * lights.len() as u64,
        width as u64 * height as u64,
    );
    let head = Head {
        header,
        views,
        lights,
        width,
        height,
        rotations,
        color_model,
        color_mean,
        color_transform,
    };
    let mut scalar = Scalar::F32;
    for c in 0..3 {
        let this = match input.u8("a scalar size")? {
            2 => Scalar::F16,
            4 => Scalar::F32,
            8 => Scalar::F64,
            other => {
                return Err(input.bad(format!(
                    "channel {c}: scalar size {other} (expected 2, 4 or 8)"
                )));
            }
        };
        if c > 0 && scalar != this {
            return Err(input.bad("channels with different scalar sizes"));
        }
        scalar = this;
        let components = input.counted(MAX_COMPONENTS, "a component count")?.max(1) as u64;
        let rows = input.u32("a row count")? as u64;
        let columns = input.u32("a column count")? as u64;
        if rows != pairs || columns != pixels {
            return Err(input.bad(format!(
                    "channel {c} is a {rows} x {columns} matrix, the header implies {pairs} (light, view) pairs x {pixels} pixels"
                )));
        }
        channel(&mut input, &head, c, this, components)?;
    }
    if input.left != 0 {
        return Err(input.bad(format!("{} bytes follow the last matrix", input.left)));
    }
    Ok((head, scalar))
}

/// The signature and the header up to the direction lists, and whether rotation matrices
/// follow the image size.
fn parse_header(input: &mut Input<'_>) -> Result<(DfmfHeader, bool), BtfError> {
    let signature = input.bytes(SIGNATURE.len() as u64, "the signature")?;
    if signature != SIGNATURE {
        return Err(input.bad(format!(
            "the file starts with {:?}, expected \"!DFMF08FC\"",
            String::from_utf8_lossy(&signature)
        )));
    }
    // An optional 'R' says rotation matrices follow the image size; the reader peeks at it.
    let mut header_start = input.bytes(1, "the header")?;
    let rotations_included = header_start[0] == b'R';
    if rotations_included {
        header_start = Vec::new();
    }
    let rest = input.bytes(
        COMMON_HEADER_BYTES as u64 - header_start.len() as u64,
        "the header",
    )?;
    header_start.extend(rest);
    let h = &header_start;
    let word = |o: usize| u32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
    let float = |o: usize| f32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
    let text = |o: usize| {
        let b = &h[o..o + 80];
        let end = b.iter().position(|&c| c == 0).unwrap_or(80);
        String::from_utf8_lossy(&b[..end]).into_owned()
    };
    let size = word(0);
    let mut header = DfmfHeader {
        version: word(4),
        measurement_setup: text(8),
        image_sensor: text(88),
        light_source: text(168),
        ppmm: float(248),
        rgb: [float(252), float(256), float(260)],
        ..DfmfHeader::default()
    };
    let mut read = COMMON_HEADER_BYTES;
    if header.version > 1 {
        header.cosine_flag = input.u32("the cosine flag")?;
        read += 4;
    }
    if header.version > 2 {
        let len = input.counted(MAX_TEXT, "the XML length")?;
        header.xml = input.text(len as u64, "the XML")?;
        read += 4 + len;
    }
    if header.version > 3 {
        let count = input.counted(16, "the channel count")?;
        for _ in 0..count {
            let len = input.counted(MAX_TEXT, "a channel name length")?;
            header
                .channel_names
                .push(input.text(len as u64, "a channel name")?);
            read += 4 + len;
        }
        read += 4;
    } else {
        header.channel_names = vec!["R".into(), "G".into(), "B".into()];
    }
    if read != size {
        return Err(input.bad(format!(
            "the header says it is {size} bytes, its fields take {read}"
        )));
    }
    if header.channel_names.len() != 3 {
        return Err(input.bad(format!(
            "{} channels; only 3-channel files are supported",
            header.channel_names.len()
        )));
    }
    Ok((header, rotations_included))
}

/// The view directions, each followed by the light directions (the same list for every view).
fn parse_directions(input: &mut Input<'_>) -> Result<(Vec<Spherical>, Vec<Spherical>), BtfError> {
    let view_count = input.counted(MAX_DIRECTIONS, "the view count")?;
    let mut views = Vec::with_capacity(view_count as usize);
    let mut lights: Vec<Spherical> = Vec::new();
    for v in 0..view_count {
        views.push(input.direction("a view direction")?);
        let light_count = input.counted(MAX_DIRECTIONS, "the light count")?;
        if v > 0 && light_count as usize != lights.len() {
            return Err(input.bad(format!(
                "view {v} lists {light_count} lights, view 0 listed {}",
                lights.len()
            )));
        }
        for _ in 0..light_count {
            let l = input.direction("a light direction")?;
            if v == 0 {
                lights.push(l);
            }
        }
    }
    Ok((views, lights))
}

impl Dfmf {
    /// Reads and checks a DFMF file (every matrix as f32).
    ///
    /// # Errors
    ///
    /// `BtfError::Io` when the file cannot be read; `BtfError::BadInput` naming the file when it
    /// is not a DFMF file, is truncated, or its header, sizes or values are out of range.
    pub fn read(path: impl AsRef<Path>) -> Result<Dfmf, BtfError> {
        let mut channels = Vec::with_capacity(3);
        let input = Input::file(path.as_ref())?;
        let (head, scalar) = parse(input, |input, head, _, scalar, components| {
            let pairs = (head.views.len() * head.lights.len()) as u64;
            let pixels = head.width as u64 * head.height as u64;
            let singular_values = input
                .scalars(scalar, components, "the singular values")?
                .into_iter()
                .map(f64::from)
                .collect();
            let u = input.scalars(scalar, pairs * components, "U")?;
            let sxv = input.scalars(scalar, pixels * components, "S·V")?;
            channels.push(DfmfChannel {
                singular_values,
                u,
                sxv,
            });
            Ok(())
        })?;
        Ok(Dfmf {
            path: path.as_ref().to_path_buf(),
            header: head.header,
            views: head.views,
            lights: head.lights,
            width: head.width,
            height: head.height,
            rotations: head.rotations,
            color_model: head.color_model,
            color_mean: head.color_mean,
            color_transform: head.color_transform,
            scalar,
            channels,
        })
    }

    /// Writes the file atomically (a temporary sibling renamed into place); an existing file is
    /// replaced only with `force`.
    ///
    /// # Errors
    ///
    /// When `path` exists and `force` is false, or when writing or renaming fails
    /// (`BtfError::Io`); nothing is left at `path` then.
    pub fn write(&self, path: impl AsRef<Path>, force: bool) -> Result<(), BtfError> {
        let path = path.as_ref();
        if path.exists() && !force {
            return Err(BtfError::bad(path, Problem::OutputExists));
        }
        self.check_shapes()?;
        crate::atomic::write_file(path, |out| self.encode(out))
    }

    fn check_shapes(&self) -> Result<(), BtfError> {
        let pairs = self.views.len() * self.lights.len();
        let pixels = self.width as usize * self.height as usize;
        let ok = self.channels.len() == 3
            && self.header.channel_names.len() == 3
            && self.channels.iter().all(|c| {
                c.components() >= 1
                    && c.u.len() == pairs * c.components()
                    && c.sxv.len() == pixels * c.components()
            });
        if ok {
            Ok(())
        } else {
            Err(BtfError::NotDfmf(
                "its channels do not match the directions and the image size",
            ))
        }
    }

    fn encode(&self, out: &mut impl Write) -> std::io::Result<()> {
        let u32le = |out: &mut dyn Write, v: u32| out.write_all(&v.to_le_bytes());
        let f32le = |out: &mut dyn Write, v: f32| out.write_all(&v.to_le_bytes());
        out.write_all(SIGNATURE)?;
        if self.rotations.is_some() {
            out.write_all(b"R")?;
        }
        let h = &self.header;
        let names_bytes: u32 = h.channel_names.iter().map(|n| 4 + n.len() as u32).sum();
        let size = COMMON_HEADER_BYTES + 4 + 4 + h.xml.len() as u32 + 4 + names_bytes;
        u32le(out, size)?;
        u32le(out, 4)?;
        for text in [&h.measurement_setup, &h.image_sensor, &h.light_source] {
            let mut field = [0u8; 80];
            let n = text.len().min(79);
            field[..n].copy_from_slice(&text.as_bytes()[..n]);
            out.write_all(&field)?;
        }
        f32le(out, h.ppmm)?;
        for v in h.rgb {
            f32le(out, v)?;
        }
        u32le(out, h.cosine_flag)?;
        u32le(out, h.xml.len() as u32)?;
        out.write_all(h.xml.as_bytes())?;
        u32le(out, h.channel_names.len() as u32)?;
        for name in &h.channel_names {
            u32le(out, name.len() as u32)?;
            out.write_all(name.as_bytes())?;
        }
        u32le(out, self.views.len() as u32)?;
        for v in &self.views {
            f32le(out, v.polar_rad)?;
            f32le(out, v.azimuth_rad)?;
            u32le(out, self.lights.len() as u32)?;
            for l in &self.lights {
                f32le(out, l.polar_rad)?;
                f32le(out, l.azimuth_rad)?;
            }
        }
        u32le(out, self.width)?;
        u32le(out, self.height)?;
        if let Some(rotations) = &self.rotations {
            u32le(out, rotations.len() as u32)?;
            for m in rotations {
                for v in m {
                    f32le(out, *v)?;
                }
            }
        }
        let max_components = self.channels.iter().map(DfmfChannel::components).max();
        u32le(out, max_components.unwrap_or(1) as u32)?;
        u32le(out, model_code(self.color_model))?;
        for v in self.color_mean.iter().chain(&self.color_transform) {
            f32le(out, *v)?;
        }
        let pairs = (self.views.len() * self.lights.len()) as u32;
        let pixels = self.width * self.height;
        for c in &self.channels {
            out.write_all(&[self.scalar.size()])?;
            u32le(out, c.components() as u32)?;
            u32le(out, pairs)?;
            u32le(out, pixels)?;
            // Singular values are informational (`S·V` includes them): in half floats the
            // largest ones are clamped to the format's range rather than written as infinity.
            let limit = if self.scalar == Scalar::F16 {
                65504.0
            } else {
                f32::MAX
            };
            let scalars = c.singular_values.iter().map(|&s| (s as f32).min(limit));
            for v in scalars
                .chain(c.u.iter().copied())
                .chain(c.sxv.iter().copied())
            {
                match self.scalar {
                    Scalar::F16 => out.write_all(&f16::from_f32(v).to_le_bytes())?,
                    Scalar::F32 => out.write_all(&v.to_le_bytes())?,
                    Scalar::F64 => out.write_all(&(v as f64).to_le_bytes())?,
                }
            }
        }
        Ok(())
    }

    /// A DFMF file holding a factorised material, half floats: per-channel terms as they are
    /// (an imported file written back), shared terms made in linear space as colour model RGB
    /// with every channel repeating the shared coefficients.
    ///
    /// # Errors
    ///
    /// `BtfError::NotDfmf` for terms a DFMF file cannot hold (clustered or quantised terms, or
    /// light and view layouts it has no direction lists for).
    pub fn from_factorised(f: &FactorisedBtf) -> Result<Dfmf, BtfError> {
        let info = f.info();
        let (lights, views) = (f.light_layout().len(), f.view_layout().len());
        let (w, h) = (info.image_width as usize, info.image_height as usize);
        // A channel from its terms: `a(pair, j)` with pairs light-major, `s(texel, j)` with
        // texels from the top.
        let channel = |k: usize,
                       a: &dyn Fn(usize, usize) -> f16,
                       s: &dyn Fn(usize, usize) -> f16| {
            let mut u = vec![0.0f32; lights * views * k];
            let mut sxv = vec![0.0f32; w * h * k];
            for light in 0..lights {
                for view in 0..views {
                    for j in 0..k {
                        u[(view * lights + light) * k + j] = a(light * views + view, j).to_f32();
                    }
                }
            }
            for t in 0..w * h {
                let (row_from_top, column) = (t / w, t % w);
                let file_pixel = (h - 1 - row_from_top) * w + column;
                for j in 0..k {
                    sxv[file_pixel * k + j] = s(t, j).to_f32();
                }
            }
            let norm = |m: &[f32], j: usize| {
                m.iter()
                    .skip(j)
                    .step_by(k)
                    .map(|&x| (x as f64).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            let singular_values = (0..k).map(|j| norm(&u, j) * norm(&sxv, j)).collect();
            DfmfChannel {
                singular_values,
                u,
                sxv,
            }
        };
        let (color_model, channels, names) = match f.terms() {
            Terms::Quantised(_) => {
                return Err(BtfError::NotDfmf(
                    "quantised factors have no DFMF form: DFMF holds half floats, one basis per channel",
                ));
            }
            Terms::Shared { clusters, .. } if *clusters > 1 => {
                return Err(BtfError::NotDfmf(
                    "clustered factors (local PCA) have no DFMF form: DFMF has one basis per channel",
                ));
            }
            Terms::Shared {
                rank,
                space: FactorSpace::Linear,
                spatial,
                angular,
                ..
            } => {
                let k = *rank as usize;
                let channels = (0..3)
                    .map(|c| {
                        channel(k, &|pair, j| angular[pair * k + j], &|t, j| {
                            spatial[(j * w * h + t) * 3 + c]
                        })
                    })
                    .collect();
                (ColorModel::Rgb, channels, ["R", "G", "B"])
            }
            Terms::Shared { .. } => {
                return Err(BtfError::NotDfmf(
                    "colour model RGB needs a linear factorisation (sRGB factors are not linear)",
                ));
            }
            Terms::PerChannel {
                color_model,
                channels,
            } => {
                let channels = channels
                    .iter()
                    .map(|ch| {
                        let k = ch.rank as usize;
                        channel(k, &|pair, j| ch.angular[pair * k + j], &|t, j| {
                            ch.spatial[t * k + j]
                        })
                    })
                    .collect();
                let names = match color_model {
                    ColorModel::Rgb => ["R", "G", "B"],
                    ColorModel::LogYuv => ["Y", "U", "V"],
                };
                (*color_model, channels, names)
            }
        };
        Ok(Dfmf {
            path: PathBuf::from(format!("{}.btf", info.name)),
            header: DfmfHeader {
                version: 4,
                measurement_setup: "btf-core factorisation".into(),
                image_sensor: "synthetic".into(),
                light_source: "synthetic".into(),
                ppmm: 1.0,
                rgb: [1.0; 3],
                cosine_flag: 0,
                xml: String::new(),
                channel_names: names.map(String::from).to_vec(),
            },
            views: f.view_layout().directions().to_vec(),
            lights: f.light_layout().directions().to_vec(),
            width: info.image_width,
            height: info.image_height,
            rotations: None,
            color_model,
            color_mean: [0.0; 3],
            color_transform: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            scalar: Scalar::F16,
            channels,
        })
    }

    /// Linear RGB of pixel (`x`, `row_from_top`) for `light` and `view` (storage indices), as
    /// the reference loader decodes it (colour model 11 clamps to `[0, 1]`).
    ///
    /// # Panics
    /// When an index or the pixel is outside the file's directions or image.
    pub fn fetch(&self, light: usize, view: usize, x: u32, row_from_top: u32) -> [f32; 3] {
        let pair = view * self.lights.len() + light;
        let y_from_bottom = self.height.saturating_sub(1 + row_from_top) as usize;
        let pixel = y_from_bottom * self.width as usize + x as usize;
        let c: [f32; 3] = std::array::from_fn(|i| {
            let ch = &self.channels[i];
            let k = ch.components();
            ch.u[pair * k..(pair + 1) * k]
                .iter()
                .zip(&ch.sxv[pixel * k..(pixel + 1) * k])
                .map(|(a, b)| a * b)
                .sum()
        });
        self.color_model.to_rgb(c)
    }

    /// The material description of this file: measured light and view layouts, linear f32.
    pub fn info(&self) -> MaterialInfo {
        material_info(
            &self.path,
            &self.lights,
            &self.views,
            self.width,
            self.height,
        )
    }
}

/// A DFMF file's material: named after the file, its measured directions as the layouts, linear
/// f32 (what its factors decode to).
fn material_info(
    path: &Path,
    lights: &[Spherical],
    views: &[Spherical],
    width: u32,
    height: u32,
) -> MaterialInfo {
    MaterialInfo {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "dfmf".into()),
        light_layout: LayoutSpec::Measured {
            directions: lights.to_vec(),
        },
        view_layout: LayoutSpec::Measured {
            directions: views.to_vec(),
        },
        image_width: width,
        image_height: height,
        encoding: Encoding::LinearF32,
    }
}

/// Reads a DFMF file as a factorised material that keeps the file's own factors: per channel, in
/// its colour model, as half floats ([`Terms::PerChannel`]). The matrices stream from the file
/// into their final place a block at a time (light-major coefficients, rows from the top), so
/// memory is the factors' half floats and one block: the file's size for a half-float file.
/// Files with more than [`MAX_RANK`] components in a channel, or values beyond half-float range,
/// are refused (`pack --decode` still expands those to images).
///
/// # Errors
///
/// As [`Dfmf::read`], and `BtfError::BadInput` for a channel of more than [`MAX_RANK`]
/// components or a value beyond half-float range.
pub fn import(path: impl AsRef<Path>) -> Result<FactorisedBtf, BtfError> {
    import_input(Input::file(path.as_ref())?)
}

/// [`import`] of a file's bytes already in memory (a browser has no files), named `name` in
/// errors and in the material.
///
/// # Errors
///
/// As [`import`].
pub fn import_bytes(name: &Path, bytes: &[u8]) -> Result<FactorisedBtf, BtfError> {
    import_input(Input::memory(name, bytes))
}

fn import_input(input: Input<'_>) -> Result<FactorisedBtf, BtfError> {
    let path = &input.path.clone();
    let mut channels = Vec::with_capacity(3);
    let (head, _) = parse(input, |input, head, c, scalar, components| {
        let (lights, views) = (head.lights.len(), head.views.len());
        let (w, h) = (head.width as usize, head.height as usize);
        if components > MAX_RANK as u64 {
            return Err(input.bad(format!(
                "channel {c} has {components} components; at most {MAX_RANK} per channel are kept as factors (pack --decode expands the file to images instead)"
            )));
        }
        if c == 0 {
            // The layouts must be usable before megabytes of factors are read.
            let info = material_info(path, &head.lights, &head.views, head.width, head.height);
            crate::material::Btf::new(info).map_err(|e| with_path(e, path))?;
        }
        let k = components as usize;
        // The whole channel must be in the file before its factors are allocated.
        let values = components + (lights * views + w * h) as u64 * components;
        input.need(
            values.saturating_mul(scalar.size() as u64),
            "a channel's factors",
        )?;
        input.scalars_each(scalar, components, "the singular values", |_, _| {})?;
        // The first value beyond half-float range, if any.
        let mut too_large: Option<(&str, f32)> = None;
        let mut half = |v: f32, what: &'static str| {
            let x = f16::from_f32(v);
            if !x.is_finite() && too_large.is_none() {
                too_large = Some((what, v));
            }
            x
        };
        let mut angular = vec![f16::ZERO; lights * views * k];
        input.scalars_each(scalar, (lights * views * k) as u64, "U", |i, v| {
            let (pair, j) = (i / k, i % k);
            let (view, light) = (pair / lights, pair % lights);
            angular[(light * views + view) * k + j] = half(v, "U");
        })?;
        let mut spatial = vec![f16::ZERO; w * h * k];
        input.scalars_each(scalar, (w * h * k) as u64, "S·V", |i, v| {
            let (pixel, j) = (i / k, i % k);
            let (row_from_bottom, column) = (pixel / w, pixel % w);
            spatial[((h - 1 - row_from_bottom) * w + column) * k + j] = half(v, "S·V");
        })?;
        if let Some((what, v)) = too_large {
            return Err(input.bad(format!(
                "channel {c}'s {what}: {v} is beyond half-float range; pack --decode expands the file to images instead"
            )));
        }
        channels.push(ChannelTerms {
            rank: components as u32,
            spatial,
            angular,
        });
        Ok(())
    })?;
    let info = material_info(path, &head.lights, &head.views, head.width, head.height);
    // `parse` calls back once per channel of three, or fails.
    let channels: [ChannelTerms; 3] = channels
        .try_into()
        .map_err(|_| BtfError::bad(path, Problem::Manifest("not three channels".into())))?;
    FactorisedBtf::from_terms(
        info,
        Terms::PerChannel {
            color_model: head.color_model,
            channels,
        },
    )
    .map_err(|e| with_path(e, path))
}

/// `e` naming `path` (a material built from a file is named after the file's stem).
fn with_path(e: BtfError, path: &Path) -> BtfError {
    match e {
        BtfError::BadInput { problem, .. } => BtfError::BadInput {
            path: path.to_path_buf(),
            problem,
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small file: 4 lights, 3 views, 5 x 2 pixels, log-YUV, 2 components.
    pub(crate) fn small(scalar: Scalar, rotations: bool) -> Dfmf {
        let dirs = |n: usize| {
            (0..n)
                .map(|i| Spherical {
                    polar_rad: 0.2 * i as f32,
                    azimuth_rad: 1.1 * i as f32,
                })
                .collect::<Vec<_>>()
        };
        let value = |i: usize, c: usize| ((i * 7 + c * 3) % 13) as f32 / 16.0 - 0.375;
        Dfmf {
            path: "small.btf".into(),
            header: DfmfHeader {
                version: 4,
                measurement_setup: "test".into(),
                channel_names: vec!["Y".into(), "U".into(), "V".into()],
                xml: "<x/>".into(),
                ..DfmfHeader::default()
            },
            views: dirs(3),
            lights: dirs(4),
            width: 5,
            height: 2,
            rotations: rotations.then(|| vec![[0.5; 9]]),
            color_model: ColorModel::LogYuv,
            color_mean: [0.1, 0.2, 0.3],
            color_transform: [0.0; 9],
            scalar,
            channels: (0..3)
                .map(|c| DfmfChannel {
                    singular_values: vec![2.0, 1.0],
                    u: (0..12 * 2).map(|i| value(i, c)).collect(),
                    sxv: (0..10 * 2).map(|i| value(i + 5, c)).collect(),
                })
                .collect(),
        }
    }

    #[test]
    fn write_then_read_round_trips_for_every_precision() {
        let tmp = tempfile::tempdir().unwrap();
        for scalar in [Scalar::F16, Scalar::F32, Scalar::F64] {
            for rotations in [false, true] {
                let path = tmp.path().join(format!("{scalar:?}{rotations}.btf"));
                let mut d = small(scalar, rotations);
                d.path = path.clone();
                d.write(&path, false).unwrap();
                let back = Dfmf::read(&path).unwrap();
                // The test values are exact in half precision.
                assert_eq!(back, d, "{scalar:?} rotations {rotations}");
                // And writing what was read gives the same bytes.
                let again = tmp.path().join("again.btf");
                back.write(&again, true).unwrap();
                assert_eq!(
                    std::fs::read(&again).unwrap(),
                    std::fs::read(&path).unwrap()
                );
            }
        }
    }

    #[test]
    fn import_keeps_the_files_factors_and_decodes_as_fetch() {
        let tmp = tempfile::tempdir().unwrap();
        for model in [ColorModel::LogYuv, ColorModel::Rgb] {
            let path = tmp.path().join(format!("{model:?}.btf"));
            let mut d = small(Scalar::F16, false);
            d.color_model = model;
            d.path = path.clone();
            d.write(&path, false).unwrap();
            let f = import(&path).unwrap();
            let Terms::PerChannel {
                color_model,
                channels,
            } = f.terms()
            else {
                panic!("per-channel terms")
            };
            assert_eq!(*color_model, model);
            assert_eq!(channels.each_ref().map(|c| c.rank), [2, 2, 2]);
            assert_eq!(f.info().name, format!("{model:?}"));
            let mut negatives = 0;
            for light in 0..4 {
                let (slice, clamped) = f.reconstruct_slice(light);
                let mut count = 0;
                for view in 0..3 {
                    for y in 0..2 {
                        for x in 0..5 {
                            let want = d.fetch(light as usize, view, x, y);
                            count += want.iter().filter(|v| **v < 0.0).count() as u64;
                            let got = slice.texel(view as u32, x, y);
                            for k in 0..3 {
                                assert!(
                                    (got[k] - want[k].max(0.0)).abs() < 1e-6,
                                    "{model:?} {got:?} vs {want:?}"
                                );
                            }
                        }
                    }
                }
                assert_eq!(clamped, count);
                negatives += count;
            }
            // The test values make RGB reconstructions dip below zero: the count is not vacuous.
            assert_eq!(negatives > 0, model == ColorModel::Rgb);
            // Written back, the factors are the file's (singular values are recomputed).
            let back = tmp.path().join(format!("{model:?}-back.btf"));
            Dfmf::from_factorised(&f)
                .unwrap()
                .write(&back, false)
                .unwrap();
            let again = Dfmf::read(&back).unwrap();
            for (a, b) in again.channels.iter().zip(&d.channels) {
                assert_eq!((&a.u, &a.sxv), (&b.u, &b.sxv));
            }
        }
    }

    #[test]
    fn import_bytes_is_import_of_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("small.btf");
        small(Scalar::F32, true).write(&path, false).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (a, b) = (import(&path).unwrap(), import_bytes(&path, &bytes).unwrap());
        assert_eq!(a.terms(), b.terms());
        assert_eq!(a.info(), b.info());
        // A truncated download is the same named error as a truncated file.
        let e = import_bytes(Path::new("cut.btf"), &bytes[..bytes.len() - 3]).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("cut.btf") && text.contains("truncated"),
            "{text}"
        );
    }

    #[test]
    fn import_refuses_what_half_floats_or_the_gpu_cannot_hold() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("big.btf");
        let mut d = small(Scalar::F32, false);
        d.channels[1].sxv[3] = 1e6;
        d.write(&path, false).unwrap();
        let err = import(&path).unwrap_err().to_string();
        assert!(
            err.contains("big.btf") && err.contains("half-float range") && err.contains("--decode"),
            "{err}"
        );
        let k = MAX_RANK as usize + 1;
        d.channels[0] = DfmfChannel {
            singular_values: vec![1.0; k],
            u: vec![0.1; 12 * k],
            sxv: vec![0.1; 10 * k],
        };
        d.channels[1].sxv[3] = 0.5;
        d.write(&path, true).unwrap();
        let err = import(&path).unwrap_err().to_string();
        assert!(err.contains("257 components"), "{err}");
    }

    #[test]
    fn from_rgb_is_finite_at_the_extremes() {
        for rgb in [
            [1e-44, 0.0, 0.0],
            [f32::MAX, 0.0, f32::MAX],
            [-1.0, f32::NAN, 1e-30],
        ] {
            for model in [ColorModel::Rgb, ColorModel::LogYuv] {
                let c = model.from_rgb(rgb);
                assert!(
                    c.iter().all(|x| x.is_finite()),
                    "{model:?} {rgb:?} -> {c:?}"
                );
            }
        }
    }

    #[test]
    fn from_rgb_inverts_to_rgb() {
        for rgb in [
            [0.5, 0.25, 0.125],
            [0.9, 0.9, 0.9],
            [0.01, 0.2, 0.05],
            [0.0, 0.0, 0.0],
        ] {
            for model in [ColorModel::Rgb, ColorModel::LogYuv] {
                let back = model.to_rgb(model.from_rgb(rgb));
                for k in 0..3 {
                    assert!(
                        (back[k] - rgb[k]).abs() < 2e-3,
                        "{model:?} {rgb:?} -> {back:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn log_yuv_decodes_as_the_reference_loader() {
        let mut d = small(Scalar::F32, false);
        // Y channel: ln(0.5 + eps), U = V = 0 (grey): RGB = 0.5 + eps-size corrections.
        for (c, ch) in d.channels.iter_mut().enumerate() {
            ch.u = [1.0, 0.0].repeat(12);
            ch.sxv = [if c == 0 { (0.5f32 + 1e-5).ln() } else { 0.0 }, 0.0].repeat(10);
        }
        let rgb = d.fetch(1, 2, 3, 1);
        let (u, v) = (1e-5, 1e-5);
        let want = [
            0.5 + 1.13983 * v,
            0.5 - 0.39465 * u - 0.5806 * v,
            0.5 + 2.03211 * u,
        ];
        for k in 0..3 {
            assert!((rgb[k] - want[k]).abs() < 1e-6, "{rgb:?} vs {want:?}");
        }
    }

    #[test]
    fn damaged_files_are_named_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("d.btf");
        small(Scalar::F16, false).write(&path, false).unwrap();
        let good = std::fs::read(&path).unwrap();
        let expect = |bytes: &[u8], needle: &str| {
            std::fs::write(&path, bytes).unwrap();
            let err = Dfmf::read(&path).unwrap_err().to_string();
            assert!(err.contains("d.btf") && err.contains(needle), "{err}");
        };
        expect(&good[..good.len() - 1], "truncated");
        expect(&[&good[..], &[0]].concat(), "follow the last matrix");
        expect(b"!FMF1xxxx", "expected");
        let mut bad = good.clone();
        bad[9..13].copy_from_slice(&7u32.to_le_bytes());
        expect(&bad, "header says");
        // Every truncation fails cleanly, none panics.
        for len in 0..good.len() {
            std::fs::write(&path, &good[..len]).unwrap();
            assert!(Dfmf::read(&path).is_err());
        }
    }
}
