//! The workspace's root package: it exists to host the cross-crate tests in `tests/` and the
//! benchmarks in `benches/`. It has no code of its own.
