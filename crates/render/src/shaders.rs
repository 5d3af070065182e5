//! WGSL sources (compiled in from the crate's `shaders/`), the `#include "file.wgsl"`
//! resolver, and validation with naga. Tests validate with exactly this resolver, so what is
//! validated is what runs.

use crate::error::RenderError;

/// Every WGSL file, by name.
pub const FILES: &[(&str, &str)] = &[
    ("common.wgsl", include_str!("../shaders/common.wgsl")),
    ("frame.wgsl", include_str!("../shaders/frame.wgsl")),
    ("light.wgsl", include_str!("../shaders/light.wgsl")),
    (
        "environment.wgsl",
        include_str!("../shaders/environment.wgsl"),
    ),
    ("tonemap.wgsl", include_str!("../shaders/tonemap.wgsl")),
    (
        "shade_entry.wgsl",
        include_str!("../shaders/shade_entry.wgsl"),
    ),
    ("angular.wgsl", include_str!("../shaders/angular.wgsl")),
    (
        "btf_sample.wgsl",
        include_str!("../shaders/btf_sample.wgsl"),
    ),
    ("btf.wgsl", include_str!("../shaders/btf.wgsl")),
    (
        "btf_factorised.wgsl",
        include_str!("../shaders/btf_factorised.wgsl"),
    ),
    (
        "factor_sample.wgsl",
        include_str!("../shaders/factor_sample.wgsl"),
    ),
    (
        "factor_environment.wgsl",
        include_str!("../shaders/factor_environment.wgsl"),
    ),
    ("pbr.wgsl", include_str!("../shaders/pbr.wgsl")),
    ("fallback.wgsl", include_str!("../shaders/fallback.wgsl")),
    ("screen.wgsl", include_str!("../shaders/screen.wgsl")),
    (
        "background.wgsl",
        include_str!("../shaders/background.wgsl"),
    ),
    ("resolve.wgsl", include_str!("../shaders/resolve.wgsl")),
];

/// The shader programs (one WGSL entry file each, with `fs_main` and `vs_main`, or `vs_screen`
/// for the screen programs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Program {
    /// BTF materials stored as images (resident light slices).
    Btf,
    /// Factorised BTF materials (every light resident).
    Factorised,
    /// The GGX metallic-roughness reference material.
    Pbr,
    /// One loud colour.
    Fallback,
    /// The environment behind the scene (a screen program).
    Background,
    /// The progressive mode's running mean and output (a screen program).
    Resolve,
}

impl Program {
    /// All programs.
    pub const ALL: [Program; 6] = [
        Program::Btf,
        Program::Factorised,
        Program::Pbr,
        Program::Fallback,
        Program::Background,
        Program::Resolve,
    ];

    /// Programs that draw a full-screen triangle (`vs_screen`) instead of a mesh.
    pub fn is_screen(self) -> bool {
        matches!(self, Program::Background | Program::Resolve)
    }

    /// The entry file.
    pub fn file(self) -> &'static str {
        match self {
            Program::Btf => "btf.wgsl",
            Program::Factorised => "btf_factorised.wgsl",
            Program::Pbr => "pbr.wgsl",
            Program::Fallback => "fallback.wgsl",
            Program::Background => "background.wgsl",
            Program::Resolve => "resolve.wgsl",
        }
    }
}

fn lookup(name: &str) -> Option<&'static str> {
    FILES.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// Expands `#include "name.wgsl"` lines (each file at most once, depth first) in `source`.
///
/// # Errors
///
/// [`RenderError::Shader`] naming the including file when an `#include` names a file that is
/// not among the embedded shaders.
pub fn resolve_source(name: &str, source: &str) -> Result<String, RenderError> {
    let mut out = String::new();
    let mut included = Vec::new();
    expand(name, source, &mut out, &mut included)?;
    Ok(out)
}

fn expand(
    name: &str,
    source: &str,
    out: &mut String,
    included: &mut Vec<String>,
) -> Result<(), RenderError> {
    for line in source.lines() {
        let Some(rest) = line.trim().strip_prefix("#include") else {
            out.push_str(line);
            out.push('\n');
            continue;
        };
        let target = rest.trim().trim_matches('"');
        if included.iter().any(|i| i == target) {
            continue;
        }
        let text = lookup(target).ok_or_else(|| RenderError::Shader {
            name: name.to_string(),
            message: format!("#include of unknown file '{target}'"),
        })?;
        included.push(target.to_string());
        expand(target, text, out, included)?;
    }
    Ok(())
}

/// The resolved source of a program.
///
/// # Errors
///
/// [`RenderError::Shader`] when the program's file is not among the embedded shaders, and the
/// errors of [`resolve_source`] for its includes.
pub fn program_source(program: Program) -> Result<String, RenderError> {
    let file = program.file();
    let text = lookup(file).ok_or_else(|| RenderError::Shader {
        name: file.to_string(),
        message: "the program's file is not among the embedded shaders".into(),
    })?;
    resolve_source(file, text)
}

/// What the shaders may use beyond naga's defaults: `unpack2x16float` (core WGSL; wgpu grants it
/// on every backend the renderer runs on).
pub const CAPABILITIES: naga::valid::Capabilities =
    naga::valid::Capabilities::SHADER_FLOAT16_IN_FLOAT32;

/// Parses and validates WGSL with naga, returning the module (for reflection) or naga's
/// diagnostic.
///
/// # Errors
///
/// [`RenderError::Shader`] naming `name`, with naga's diagnostic, when `source` does not parse
/// as WGSL or the module fails validation with [`CAPABILITIES`].
pub fn validate(name: &str, source: &str) -> Result<naga::Module, RenderError> {
    let fail = |message: String| RenderError::Shader {
        name: name.to_string(),
        message,
    };
    let module =
        naga::front::wgsl::parse_str(source).map_err(|e| fail(e.emit_to_string(source)))?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), CAPABILITIES)
        .validate(&module)
        .map_err(|e| fail(e.emit_to_string(source)))?;
    Ok(module)
}
