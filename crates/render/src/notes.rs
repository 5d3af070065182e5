//! What the renderer has to say about the scenes it draws, as values: a material drawn without
//! the environment's light and why, one drawn in the fallback colour, a mesh replaced, a shader
//! or the GPU failing. `Display` states the fact; advice (which atlas-cli command would help) is
//! the caller's to add where the note is shown (the viewer's log panel, a command's output), and
//! callers decide by variant, never by the text.

use crate::error::{MeshProblem, ShaderError};
use std::fmt;

/// One thing the renderer logged (each distinct note once, not every frame).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Note {
    /// `material` is drawn without the environment's light.
    UnlitByEnvironment {
        /// The material's name.
        material: String,
        /// Why.
        why: Unlit,
    },
    /// `material` is on the GPU in another form than it is stored in (e.g. block-compressed
    /// data decoded on a device without block compression).
    Substituted {
        /// The material's name.
        material: String,
        /// What was substituted, and why.
        what: String,
    },
    /// `material` could not be put on the GPU (it is drawn in the fallback colour).
    MaterialFailed {
        /// The material's name.
        material: String,
        /// The error.
        error: String,
    },
    /// `material` is not on the GPU this frame (or a slice failed): drawn in magenta.
    MaterialUnavailable {
        /// The material's name.
        material: String,
        /// Which kind of material.
        kind: MaterialKind,
    },
    /// An object's material failed to load before it reached the renderer: drawn in magenta.
    MaterialMissing {
        /// Why it failed.
        why: String,
    },
    /// A mesh that cannot be drawn, replaced by a default cube.
    MeshReplaced {
        /// The mesh's name.
        mesh: String,
        /// What is wrong with it.
        why: MeshProblem,
    },
    /// A light slice that failed to load (the material is drawn in magenta until it loads).
    SliceFailed {
        /// The material's name.
        material: String,
        /// The light slice.
        light: u32,
        /// The source's error.
        error: String,
    },
    /// The thread loading `material`'s light slices stopped.
    LoaderStopped {
        /// The material's name.
        material: String,
    },
    /// A program that failed to compile or to make a pipeline (its objects are drawn with the
    /// fallback colour).
    Shader(ShaderError),
    /// An error the GPU device reported.
    Gpu(String),
}

/// Why a material takes no light from the environment.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Unlit {
    /// An image BTF: the environment's sum runs over every light direction, and only the slices
    /// the scene's lights need are resident.
    ImageBtf {
        /// Light directions the sum would need resident.
        lights: usize,
    },
    /// Factors the GPU's environment sum is not built for.
    SumNotBuilt {
        /// What those factors are.
        factors: UnsummedFactors,
    },
}

/// Factors the GPU's environment sum does not take: it sums one global basis of shared terms,
/// up to a rank.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnsummedFactors {
    /// Per-channel factors (DFMF): a color model per channel, not one basis.
    PerChannel,
    /// Vector-quantised terms.
    Quantised {
        /// Codebook clusters.
        clusters: u32,
    },
    /// Local PCA: a basis per cluster.
    LocalPca {
        /// Clusters.
        clusters: u32,
    },
    /// More terms than the sum takes.
    RankOver {
        /// Terms kept.
        rank: u32,
        /// Terms the sum takes.
        max_rank: u32,
    },
}

impl fmt::Display for UnsummedFactors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UnsummedFactors::PerChannel => write!(f, "per-channel (DFMF) factors"),
            UnsummedFactors::Quantised { clusters } => {
                write!(f, "quantised factors ({clusters} clusters)")
            }
            UnsummedFactors::LocalPca { clusters } => write!(f, "local PCA ({clusters} clusters)"),
            UnsummedFactors::RankOver { rank, max_rank } => {
                write!(f, "rank {rank} (the sum takes up to {max_rank})")
            }
        }
    }
}

impl fmt::Display for Unlit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unlit::ImageBtf { .. } => write!(
                f,
                "an image BTF would need every light slice resident (the sum runs over every \
                 light direction)"
            ),
            Unlit::SumNotBuilt { factors } => {
                write!(f, "the GPU's environment sum is not built for {factors}")
            }
        }
    }
}

/// Which kind of material a note is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MaterialKind {
    /// Images of light slices.
    ImageBtf,
    /// Factors.
    Factorised,
}

/// How a material takes the environment's light (the residency panel's line).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum EnvironmentLight {
    /// Not at all.
    Unlit(Unlit),
    /// The exact sum over every light direction (a factorised material).
    Summed {
        /// Light directions, all resident.
        lights: usize,
    },
    /// The fitted mode: its sun as a light and a quadratic against the light directions'
    /// moments (a factorised material).
    Fitted {
        /// Light directions whose moments are fitted.
        lights: usize,
    },
}

/// What the note for a material unlit by the environment says after its name.
pub const UNLIT_BY_ENVIRONMENT: &str = "takes no light from the environment";

impl Note {
    /// The level it is logged at: errors for what is drawn wrongly, warnings for what is drawn
    /// otherwise than asked.
    pub fn level(&self) -> log::Level {
        match self {
            Note::UnlitByEnvironment { .. } | Note::Substituted { .. } => log::Level::Warn,
            _ => log::Level::Error,
        }
    }
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Note::UnlitByEnvironment { material, why } => {
                write!(f, "'{material}' {UNLIT_BY_ENVIRONMENT}: {why}")
            }
            Note::Substituted { material, what } => write!(f, "{material}: {what}"),
            Note::MaterialFailed { material, error } => write!(f, "{material}: {error}"),
            Note::MaterialUnavailable { material, kind } => {
                let kind = match kind {
                    MaterialKind::ImageBtf => "BTF material",
                    MaterialKind::Factorised => "factorised material",
                };
                write!(
                    f,
                    "{kind} '{material}' is not available; drawing it magenta"
                )
            }
            Note::MaterialMissing { why } => {
                write!(f, "material failed to load ({why}); drawing it magenta")
            }
            Note::MeshReplaced { mesh, why } => {
                write!(
                    f,
                    "mesh '{mesh}' cannot be drawn ({why}); drawing a default cube"
                )
            }
            Note::SliceFailed {
                material,
                light,
                error,
            } => write!(f, "{material}: light slice {light} failed to load: {error}"),
            Note::LoaderStopped { material } => write!(f, "{material}: the slice loader stopped"),
            Note::Shader(e) => write!(f, "{e}; drawing its objects with the fallback colour"),
            Note::Gpu(message) => write!(f, "GPU error: {message}"),
        }
    }
}

impl fmt::Display for EnvironmentLight {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvironmentLight::Unlit(Unlit::ImageBtf { lights }) => write!(
                f,
                "not lit by the environment: its sum needs all {lights} light slices resident"
            ),
            EnvironmentLight::Unlit(Unlit::SumNotBuilt { factors }) => {
                write!(f, "not lit by the environment ({factors})")
            }
            EnvironmentLight::Summed { lights } => write!(
                f,
                "lit by the environment: all {lights} light directions resident (factorised)"
            ),
            EnvironmentLight::Fitted { lights } => write!(
                f,
                "lit by the environment, fitted: its sun as a light and a quadratic against \
                 {lights} light directions' moments (factorised)"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unlit_note_names_the_material_and_the_reason() {
        let note = Note::UnlitByEnvironment {
            material: "fabric".into(),
            why: Unlit::ImageBtf { lights: 81 },
        };
        assert_eq!(note.level(), log::Level::Warn);
        let text = note.to_string();
        assert!(
            text.starts_with("'fabric' takes no light from the environment"),
            "{text}"
        );
        let failed = Note::MaterialFailed {
            material: "leather".into(),
            error: "over budget".into(),
        };
        assert_eq!(failed.level(), log::Level::Error);
        assert_eq!(failed.to_string(), "leather: over budget");
    }
}
