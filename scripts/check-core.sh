#!/usr/bin/env bash
# btf-core must stay usable by another engine on its own: no GPU or windowing crate anywhere in
# its dependency tree (normal and build dependencies), and it must build for the web.
set -euo pipefail
cd "$(dirname "$0")/.."

tree=$(cargo tree -p btf-core -e normal,build --prefix none --format '{p}')
if echo "$tree" | grep -Ei '^(wgpu|naga|egui|eframe|winit)[ -]'; then
    echo "error: btf-core depends on a GPU/UI crate (listed above)" >&2
    exit 1
fi
echo "btf-core dependency tree: $(echo "$tree" | sort -u | wc -l) crates, no wgpu/naga/egui/winit"

if rustup target list --installed 2>/dev/null | grep -q '^wasm32-unknown-unknown$' \
    || rustup target add wasm32-unknown-unknown; then
    cargo build -p btf-core --target wasm32-unknown-unknown
    echo "btf-core builds for wasm32-unknown-unknown"
else
    echo "WARNING: the wasm32-unknown-unknown target cannot be installed here; skipped only the wasm build" >&2
fi
