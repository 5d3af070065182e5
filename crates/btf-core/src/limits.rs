//! The sizes btf-core accepts from a file: anything larger is treated as corrupt metadata, and
//! refused before anything is allocated.

/// The largest image side accepted (anything larger is treated as corrupt metadata).
pub const MAX_IMAGE_SIZE: u32 = 8192;
