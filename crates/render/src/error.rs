//! The render crate's error type.

use std::path::PathBuf;

/// A program that did not compile, or whose pipeline could not be made: what the renderer logs
/// (its objects are drawn with the fallback) and returns when the fallback itself fails.
#[derive(Clone, Debug, PartialEq, Eq, Hash, thiserror::Error)]
#[error("shader {name}: {message}")]
pub struct ShaderError {
    /// The shader file.
    pub name: String,
    /// naga's or wgpu's diagnostic.
    pub message: String,
}

impl From<ShaderError> for RenderError {
    fn from(e: ShaderError) -> RenderError {
        RenderError::Shader {
            name: e.name,
            message: e.message,
        }
    }
}

/// What is wrong with a mesh (its file named by [`RenderError::Mesh`]).
#[derive(Clone, Debug, PartialEq, Eq, Hash, thiserror::Error)]
pub enum MeshProblem {
    /// An extension that is none of the formats read.
    #[error("unknown mesh format (expected .obj, .gltf or .glb)")]
    UnknownFormat,
    /// The file could not be read.
    #[error("{0}")]
    Io(String),
    /// The OBJ or glTF parser's own error.
    #[error("{0}")]
    Parse(String),
    /// An index count that is zero or not a multiple of 3.
    #[error("{indices} indices do not form triangles")]
    NotTriangles {
        /// Indices.
        indices: usize,
    },
    /// An index past the vertices.
    #[error("index {index} is past the {vertices} vertices")]
    IndexPastVertices {
        /// The index.
        index: u32,
        /// Vertices.
        vertices: usize,
    },
    /// A vertex with a non-finite component.
    #[error("vertex {vertex} has a non-finite position, normal, uv or tangent")]
    NonFiniteVertex {
        /// The vertex.
        vertex: usize,
    },
    /// No normals, and none can be made.
    #[error("no normals, and every face has zero area, so none can be made")]
    ZeroAreaFaces,
    /// No texture coordinates: a BTF needs them.
    #[error("the mesh has no texture coordinates (a BTF needs them)")]
    NoTextureCoordinates,
    /// No geometry at all.
    #[error("the file holds no geometry")]
    NoGeometry,
    /// No triangles among its primitives.
    #[error("the file holds no triangle geometry")]
    NoTriangleGeometry,
    /// An OBJ face, line or point index naming an element not read yet.
    #[error("line {line}: {kind} index {index} names none of the {count} read so far")]
    ObjIndex {
        /// The line, from 1.
        line: usize,
        /// Position, texture coordinate or normal.
        kind: &'static str,
        /// The index as written.
        index: i64,
        /// Elements of that kind read so far.
        count: i64,
    },
    /// A binary glTF whose header declares another length than the file's.
    #[error("binary glTF declares {declared} bytes, the file has {actual}")]
    GlbLength {
        /// Declared.
        declared: u32,
        /// The file's.
        actual: usize,
    },
    /// An attribute naming an accessor that does not exist.
    #[error("attribute {attribute} names accessor {accessor}, but the file has {accessors}")]
    MissingAccessor {
        /// The attribute.
        attribute: String,
        /// The accessor it names.
        accessor: u64,
        /// Accessors in the file.
        accessors: u64,
    },
    /// An accessor of another type than its attribute needs.
    #[error(
        "attribute {attribute}'s accessor {accessor} is {found} of component type {component}, \
         expected {expected}"
    )]
    AccessorType {
        /// The attribute.
        attribute: String,
        /// The accessor.
        accessor: u64,
        /// Its type.
        found: String,
        /// Its component type.
        component: u64,
        /// The types and component types the attribute takes.
        expected: String,
    },
    /// More elements of a kind than a scene may hold.
    #[error("{count} {what}, over the limit of {limit}")]
    TooMany {
        /// What there are too many of.
        what: &'static str,
        /// How many.
        count: usize,
        /// The most allowed.
        limit: usize,
    },
    /// A URI naming something outside the scene's folder (or a file read without a folder).
    #[error("URI '{uri}' leaves the scene's folder (relative paths inside it only)")]
    UriOutsideFolder {
        /// The URI (its first 200 characters).
        uri: String,
    },
    /// A node reached twice from the scene's roots: a cycle, or a node with two parents.
    #[error("node {node} is reached twice from the scene's roots (a cycle or two parents)")]
    NodeGraph {
        /// The node.
        node: usize,
    },
    /// A buffer file that is not a regular file of at most the buffer's length.
    #[error("buffer '{uri}' is not a regular file of at most {limit} bytes")]
    Buffer {
        /// Its URI.
        uri: String,
        /// The most bytes it may hold.
        limit: usize,
    },
}

/// Errors from the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No GPU adapter (in CI: lavapipe is missing).
    #[error(
        "no GPU adapter found ({0}). On Linux without a GPU install Mesa's software Vulkan driver: \
         apt-get install -y mesa-vulkan-drivers (lavapipe); WGPU_BACKEND / WGPU_ADAPTER_NAME select one"
    )]
    NoAdapter(String),
    /// The adapter refused to create a device.
    #[error("cannot create a GPU device: {0}")]
    Device(String),
    /// The device was lost (driver reset, GPU removed); rendering cannot continue.
    #[error("the GPU device was lost: {0}")]
    DeviceLost(String),
    /// A WGSL source that does not parse or validate (the renderer falls back, see `shaders`).
    #[error("shader {name}: {message}")]
    Shader {
        /// The shader file.
        name: String,
        /// naga's diagnostic.
        message: String,
    },
    /// A mesh file that cannot be used.
    #[error("{}: {problem}", path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: MeshProblem,
    },
    /// An error from btf-core (a material file, a slice that failed to load).
    #[error(transparent)]
    Btf(#[from] btf_core::BtfError),
    /// Reading rendered pixels back failed.
    #[error("readback failed: {0}")]
    Readback(String),
    /// A material beyond what this device's textures (or the slot table) can hold.
    #[error("{what} exceeds {limit}")]
    TooLarge {
        /// What is too large, with its size.
        what: String,
        /// The limit, with its value.
        limit: String,
    },
    /// A material whose GPU form does not fit the memory budget.
    #[error("needs {needed} bytes on the GPU, over the budget of {budget}")]
    OverBudget {
        /// Bytes it needs.
        needed: u64,
        /// The budget (`RenderOptions::slice_budget_bytes`).
        budget: u64,
    },
    /// The thread that loads light slices could not be started.
    #[error("cannot start the slice loader: {0}")]
    Loader(std::io::Error),
}
