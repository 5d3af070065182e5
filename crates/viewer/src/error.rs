//! The viewer's one error type: what opening a material, an environment or environment factors
//! can fail with, and values given on the command line or in the page's address.

use btf_core::BtfError;
use btf_core::synth::MaterialKind;

/// Errors from the viewer's library.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// btf-core's error: the file named, and what is wrong with it.
    #[error(transparent)]
    Btf(#[from] BtfError),
    /// A built-in material that could not be generated or factorised.
    #[error("{kind}: {source}")]
    Builtin {
        /// The built-in.
        kind: MaterialKind,
        /// btf-core's error.
        source: BtfError,
    },
    /// A material or environment read from bytes that are no longer kept.
    #[error("{0}: no longer in memory")]
    NoLongerInMemory(String),
    /// Bytes of a file that is no material the viewer reads from bytes.
    #[error(
        "{0}: not a material: from a file's bytes only a Bonn DFMF .btf file or a Bonn \
         UBO2003/ATRIUM .zip archive can be read (packages and image folders are directories)"
    )]
    NotAMaterialFile(String),
    /// Environment factors that could not be made, read or fetched, and why.
    #[error("{0}")]
    EnvironmentFactors(String),
    /// A value the viewer does not take (an argument, an option in the page's address).
    #[error("{0}")]
    InvalidValue(String),
    /// A browser call that failed (a fetch, the page's own APIs), with the browser's message.
    #[error("{0}")]
    Browser(String),
}
