//! The library's error type. Every error about input data names the file (or directory) and
//! says what is wrong with it.

use crate::layout::LayoutError;
pub use crate::names::UnknownName;
use std::path::PathBuf;

/// Errors from btf-core.
#[derive(Debug, thiserror::Error)]
pub enum BtfError {
    /// The file system refused (missing file, permissions, disk full...).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// Input data that is wrong in a way [`Problem`] names.
    #[error("{}: {problem}", path.display())]
    BadInput {
        /// The offending file or directory.
        path: PathBuf,
        /// What is wrong (boxed: it is large and errors are rare).
        problem: Box<Problem>,
    },
    /// A sample needs a light slice that has not been loaded.
    #[error("light slice {light} is not resident (load it first)")]
    NotResident {
        /// The light index.
        light: u32,
    },
    /// A light index beyond the material's light layout (a caller's mistake).
    #[error("light index {light} is outside the layout's {count} directions")]
    LightOutOfRange {
        /// The index.
        light: u32,
        /// Directions in the layout.
        count: usize,
    },
    /// Data handed in whose shape or encoding does not fit where it goes (a caller's mistake).
    #[error("{found} does not fit {expected}")]
    ShapeMismatch {
        /// What the destination holds.
        expected: String,
        /// What was handed in.
        found: String,
    },
    /// A factorisation rank outside `1..=max`.
    #[error("rank {rank} is outside 1..={max}")]
    RankOutOfRange {
        /// The rank asked for.
        rank: u32,
        /// The largest rank (`factor::MAX_RANK`).
        max: u32,
    },
    /// One light's slice written to a package twice.
    #[error("light {light} written twice")]
    WrittenTwice {
        /// The light index.
        light: u32,
    },
    /// A layout, in a description handed in by the caller, that cannot be built.
    #[error("bad layout: {0}")]
    Layout(#[from] LayoutError),
    /// No encoding the encoder tried meets a rate or quality target.
    #[error("no quantised encoding meets {target}: {reached}")]
    TargetUnmet {
        /// The target.
        target: String,
        /// What the encoder reached.
        reached: String,
    },
    /// A factorisation that a DFMF file cannot hold as it is.
    #[error("a DFMF file cannot hold this factorisation: {0}")]
    NotDfmf(&'static str),
}

impl BtfError {
    /// A [`BtfError::BadInput`] for `path`.
    pub fn bad(path: impl Into<PathBuf>, problem: Problem) -> BtfError {
        BtfError::BadInput {
            path: path.into(),
            problem: Box::new(problem),
        }
    }

    /// A [`BtfError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> BtfError {
        BtfError::Io {
            path: path.into(),
            source,
        }
    }

    /// Whether this refuses to replace an existing output ([`Problem::OutputExists`]); a tool
    /// that has a way to allow it (atlas-cli's `--force`) says so.
    pub fn refuses_to_replace(&self) -> bool {
        self.problem() == Some(&Problem::OutputExists)
    }

    /// The [`Problem`], when this is bad input.
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            BtfError::BadInput { problem, .. } => Some(problem.as_ref()),
            _ => None,
        }
    }
}

/// What is wrong with an input file or directory.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Problem {
    /// `material.json` does not parse or lacks fields.
    #[error("invalid material description: {0}")]
    Manifest(String),
    /// A package written by a newer (or unknown) format version.
    #[error("unsupported format version {found} (this reader reads version {supported})")]
    Version {
        /// Version in the file.
        found: u32,
        /// Version this reader knows.
        supported: u32,
    },
    /// A layout that cannot be built.
    #[error("bad layout: {0}")]
    Layout(#[from] LayoutError),
    /// Image dimensions of zero or beyond [`crate::limits::MAX_IMAGE_SIZE`].
    #[error("image size {width}x{height} is outside 1..={max} pixels per side", max = crate::limits::MAX_IMAGE_SIZE)]
    AbsurdDimensions {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// An atlas grid with fewer cells than views, or absurdly large.
    #[error("atlas grid {columns}x{rows} does not fit {views} views")]
    BadAtlas {
        /// Columns.
        columns: u32,
        /// Rows.
        rows: u32,
        /// Views to hold.
        views: usize,
    },
    /// A slice file name that leaves the package directory (absolute, `..`, or a link outside).
    #[error("slice file '{0}' points outside the package directory")]
    PathEscapes(String),
    /// An image whose decoded pixels would take more memory than accepted (a decompression
    /// bomb, or an atlas far larger than any material needs).
    #[error(
        "image of {width}x{height} would take {bytes} bytes decoded, more than the {max} accepted"
    )]
    TooLargeDecoded {
        /// Width declared.
        width: u32,
        /// Height declared.
        height: u32,
        /// Bytes its pixels would take.
        bytes: u64,
        /// The limit.
        max: u64,
    },
    /// A path that is none of the material kinds (`crate::open::open_material`).
    #[error(
        "not a material: expected a package directory (with material.json), a folder of UTIA-style images (tl…_pl…_tv…_pv….png|exr), a Bonn UBO2003/ATRIUM .zip archive (or a folder it was unpacked to) or a Bonn DFMF .btf file"
    )]
    NotAMaterial,
    /// Two slice entries for one light.
    #[error("light {0} is listed more than once")]
    DuplicateSlice(u32),
    /// A light the caller asked for has no slice in the package.
    #[error("light {0} has no slice in this package")]
    MissingSlice(u32),
    /// A light index beyond the layout.
    #[error("light index {light} is outside the layout's {count} directions")]
    LightOutOfRange {
        /// The index.
        light: u32,
        /// Directions in the layout.
        count: usize,
    },
    /// The file's content does not match the checksum in `material.json`.
    #[error("checksum mismatch: material.json says sha256 {expected}, the file has {actual}")]
    Checksum {
        /// From the manifest.
        expected: String,
        /// Of the file.
        actual: String,
    },
    /// A block-compressed package's slice file of the wrong length.
    #[error("{format} layer of {found} bytes, expected {expected}")]
    BlockLayerSize {
        /// The package's block format.
        format: String,
        /// The layer's length.
        expected: u64,
        /// The file's.
        found: u64,
    },
    /// The image decoder failed.
    #[error("corrupt or unreadable image: {0}")]
    CorruptImage(String),
    /// An image of the wrong size.
    #[error("image is {found_width}x{found_height}, expected {width}x{height}")]
    WrongImageSize {
        /// Expected width.
        width: u32,
        /// Expected height.
        height: u32,
        /// Width found.
        found_width: u32,
        /// Height found.
        found_height: u32,
    },
    /// Not an RGB image (grey, grey+alpha, RGBA, 16-bit, ...).
    #[error(
        "image has pixel format {0}, expected 8-bit RGB (PNG, JPEG) or RGB half/float (OpenEXR)"
    )]
    PixelFormat(String),
    /// A file whose encoding differs from the material's.
    #[error("image is stored as {found}, but the material's encoding is {expected}")]
    WrongEncoding {
        /// The material's encoding.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// NaN or infinite pixel values.
    #[error("pixel ({x}, {y}) has a non-finite value {value}")]
    NonFinite {
        /// Column.
        x: u32,
        /// Row from the top.
        y: u32,
        /// The value.
        value: f32,
    },
    /// Negative radiance.
    #[error("pixel ({x}, {y}) has a negative value {value}")]
    Negative {
        /// Column.
        x: u32,
        /// Row from the top.
        y: u32,
        /// The value.
        value: f32,
    },
    /// No image named like `tl015_pl060_tv000_pv000.png` was found.
    #[error(
        "no images named by their angles (UTIA's tl{{θ}}_pl{{φ}}_tv{{θ}}_pv{{φ}}.png|exr, Bonn's tl{{θ}} pl{{φ}} tv{{θ}} pv{{φ}}.jpg|hdr) found"
    )]
    NoImages,
    /// A zip archive whose directory or an entry cannot be read (truncated, corrupt, or using
    /// a compression method this build does not read).
    #[error("corrupt or unreadable zip archive: {0}")]
    CorruptArchive(String),
    /// A zip entry whose name leaves the archive (absolute, or through `..`).
    #[error("entry '{0}' points outside the archive")]
    EntryEscapes(String),
    /// An image file, or a zip entry, whose (declared) size is beyond what an image needs or
    /// what its compressed bytes can hold (a zip bomb).
    #[error(
        "declares {declared} bytes ({compressed} stored): more than the {max} accepted for an image, or than deflate can make of what is stored (a zip bomb?)"
    )]
    EntryTooLarge {
        /// Uncompressed size declared.
        declared: u64,
        /// Compressed size.
        compressed: u64,
        /// The most accepted.
        max: u64,
    },
    /// Some (light, view) pairs have no image.
    #[error("{count} (light, view) images are missing, e.g. {examples}")]
    MissingAngles {
        /// How many.
        count: usize,
        /// The first few, named as files.
        examples: String,
    },
    /// Two files for one (light, view) pair.
    #[error("two images for the same angles: {first} and {second}")]
    DuplicateAngles {
        /// One file.
        first: String,
        /// The other.
        second: String,
    },
    /// Images of different sizes in one material.
    #[error("images of different sizes: {first} is {first_size}, {other} is {other_size}")]
    MixedImageSizes {
        /// A file of the first size.
        first: String,
        /// Its size.
        first_size: String,
        /// A file of another size.
        other: String,
        /// That size.
        other_size: String,
    },
    /// PNG and EXR (or half and float EXR) mixed in one material.
    #[error("mixed encodings: {first} is {first_encoding}, {other} is {other_encoding}")]
    MixedEncodings {
        /// One file.
        first: String,
        /// Its encoding.
        first_encoding: String,
        /// A file with another encoding.
        other: String,
        /// That encoding.
        other_encoding: String,
    },
    /// A binary data file of the wrong length.
    #[error("file holds {found} bytes, expected {expected}")]
    WrongLength {
        /// Bytes the description implies.
        expected: u64,
        /// Bytes in the file.
        found: u64,
    },
    /// Non-finite numbers in a binary data file.
    #[error("value {index} is not finite")]
    NonFiniteValue {
        /// Position of the value in the file.
        index: usize,
    },
    /// A factorised package where an image package was expected (or the reverse).
    #[error("this is a {found} package; {hint}")]
    WrongPackageKind {
        /// What the directory holds.
        found: String,
        /// How to open it.
        hint: String,
    },
    /// A malformed Bonn DFMF (`.btf`) file.
    #[error("not a readable DFMF file: {0}")]
    Dfmf(String),
    /// A file kind this build of btf-core leaves out (a cargo feature that is off).
    #[error(
        "this build cannot read or write {what} (btf-core was built without its `{feature}` feature)"
    )]
    NotBuiltIn {
        /// The kind of file.
        what: &'static str,
        /// The feature that adds it.
        feature: &'static str,
    },
    /// Output that exists and may not be replaced.
    #[error("already exists")]
    OutputExists,
}
