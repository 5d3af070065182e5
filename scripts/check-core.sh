#!/usr/bin/env bash
# btf-core must stay usable by another engine on its own: no GPU or windowing crate anywhere in
# its dependency tree (normal and build dependencies); with no default features only what
# layouts, weights, the sampler and package reading need; it must build for the web, and its
# engine example must run on a package. The crates that ship (btf-core, render) must package:
# every file their sources compile in is inside the crate.
set -euo pipefail
cd "$(dirname "$0")/.."

tree=$(cargo tree -p btf-core -e normal,build --prefix none --format '{p}')
if echo "$tree" | grep -Ei '^(wgpu|naga|egui|eframe|winit)[ -]'; then
    echo "error: btf-core depends on a GPU/UI crate (listed above)" >&2
    exit 1
fi
echo "btf-core dependency tree: $(echo "$tree" | sort -u | wc -l) crates, no wgpu/naga/egui/winit"

# The lean build: the crates an engine compiles. Anything of the optional features here is an
# error (the synthetic rig, SVD, metrics, EXR, SHA-256, rayon).
lean=$(cargo tree -p btf-core -e normal --no-default-features --prefix none --format '{p}' | cut -d' ' -f1 | sort -u)
if echo "$lean" | grep -Exi '(nalgebra|palette|exr|sha2|rayon|zip)'; then
    echo "error: btf-core without default features still depends on the crates above" >&2
    exit 1
fi
echo "btf-core without default features: $(echo "$lean" | wc -l) crates:" $lean
cargo build -p btf-core --no-default-features --lib --examples
example_pkg=$(mktemp -d)/fabric
# atlas-cli as `cargo test --workspace` builds it: these targets resolve the tests' features
# (`-p atlas-cli` alone resolves others, a second build of its dependencies that nothing else
# uses), so the test stage finds them built.
cargo build -q --workspace --bins --examples --tests
"${CARGO_TARGET_DIR:-target}/debug/atlas-cli" --quiet synth --material fabric --size 16 -o "$example_pkg"
cargo run -q -p btf-core --no-default-features --example engine -- "$example_pkg"
rm -rf "$(dirname "$example_pkg")"

if rustup target list --installed 2>/dev/null | grep -q '^wasm32-unknown-unknown$' \
    || rustup target add wasm32-unknown-unknown; then
    # A check, not a build: an rlib has nothing more to fail on, and the checked dependencies
    # are the ones the viewer's wasm clippy reads next.
    cargo check -p btf-core --target wasm32-unknown-unknown
    echo "btf-core compiles for wasm32-unknown-unknown"
else
    echo "WARNING: the wasm32-unknown-unknown target cannot be installed here; skipped only the wasm build" >&2
fi

# Packaging: every include_str!/include_bytes! target of a shipped crate is in its package.
for crate in btf-core render; do
    list=$(cargo package -p "$crate" --list --allow-dirty)
    dir=crates/$crate
    missing=0
    while IFS= read -r line; do
        src=${line%%:*}
        target=$(echo "$line" | sed -E 's/.*include_(str|bytes)!\("([^"]+)"\).*/\2/')
        resolved=$(realpath -m --relative-to="$dir" "$(dirname "$src")/$target")
        if ! echo "$list" | grep -qxF "$resolved"; then
            echo "error: $src includes $target, which is not in the $crate package" >&2
            missing=1
        fi
    done < <(grep -rnoE 'include_(str|bytes)!\("[^"]+"\)' "$dir/src" || true)
    [ "$missing" = 0 ] || exit 1
    echo "$crate packages: $(echo "$list" | wc -l) files, every compiled-in file included"
done
