#!/usr/bin/env bash
# The viewer in a web browser.
#
#   scripts/web.sh build          # writes target/web/: index.html, viewer.js, viewer_bg.wasm, environment-factors/
#   scripts/web.sh build --factors-from DIR   # the same, the environment factors copied from DIR
#   scripts/web.sh serve [PORT]   # serves target/web on http://127.0.0.1:PORT/ (default 8000)
#
# `build` compiles the viewer for wasm32-unknown-unknown (release) and runs wasm-bindgen-cli on
# it, then adds the built-in materials' environment factors (made by the native viewer, once, or
# taken from DIR as `viewer::materials::MaterialLibrary::write_environment_factors` wrote them: the
# web test does so, so that a test run builds no native viewer of its own).
# The wasm target and wasm-bindgen-cli are installed from crates.io if missing, wasm-bindgen-cli
# at the version of the `wasm-bindgen` crate in Cargo.lock (the two must match). No prebuilt
# binary is downloaded.
# The page takes the native viewer's options as its query string (see crates/viewer/src/web/mod.rs),
# e.g. http://127.0.0.1:8000/?scene=object&light=30,45 or ?material=URL-of-a.btf
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
site="$target/web"

build() {
    cd "$root"
    local factors="$target/web-environment-factors"
    local factors_from=""
    case "${1:-}" in
        --factors-from) factors_from="${2:?--factors-from needs a directory}" ;;
        "") ;;
        *) echo "usage: scripts/web.sh build [--factors-from DIR]" >&2; exit 2 ;;
    esac
    local version
    version=$(grep -A1 '^name = "wasm-bindgen"$' Cargo.lock | sed -n 's/^version = "\(.*\)"/\1/p')
    if ! rustup target list --installed | grep -q '^wasm32-unknown-unknown$'; then
        rustup target add wasm32-unknown-unknown
    fi
    if ! wasm-bindgen --version 2>/dev/null | grep -q " $version\$"; then
        # Not --locked: the CLI's own lock file names crate versions this registry may lack.
        # Optimised lightly (level 1): it runs on one file per build, and its install is on CI's
        # critical path.
        CARGO_PROFILE_RELEASE_OPT_LEVEL=1 CARGO_PROFILE_RELEASE_LTO=false \
            CARGO_PROFILE_RELEASE_CODEGEN_UNITS=16 CARGO_PROFILE_RELEASE_DEBUG=false \
            cargo install wasm-bindgen-cli --version "=$version"
    fi
    cargo build --release --target wasm32-unknown-unknown -p viewer --bin viewer
    rm -rf "$site.tmp"
    mkdir -p "$site.tmp"
    wasm-bindgen --target web --no-typescript --out-dir "$site.tmp" --out-name viewer \
        "$target/wasm32-unknown-unknown/release/viewer.wasm"
    cp web/index.html "$site.tmp/"
    # The built-ins' environment factors, which the page fetches to light them by an environment
    # (it cannot factorise them itself): made once into $target/web-environment-factors, whose names hold what
    # each was made from, and copied to the page's environment-factors/ (viewer::web::WEB_FACTORS_DIR).
    if [ -n "$factors_from" ]; then
        factors="$factors_from"
    else
        cargo run -p viewer --bin viewer -- --write-web-factors "$factors"
    fi
    cp -r "$factors" "$site.tmp/environment-factors"
    rm -rf "$site"
    mv "$site.tmp" "$site"
    local raw gz
    raw=$(stat -c %s "$site/viewer_bg.wasm")
    gz=$(gzip -9 -c "$site/viewer_bg.wasm" | wc -c)
    echo "wrote $site: viewer_bg.wasm $((raw / 1024)) KiB, $((gz / 1024)) KiB gzip'd"
}

serve() {
    local port="${1:-8000}"
    if [ ! -f "$site/index.html" ]; then
        echo "no site in $site: run scripts/web.sh build first" >&2
        exit 1
    fi
    echo "serving $site on http://127.0.0.1:$port/ (Ctrl-C stops)"
    # Python's server maps .wasm to application/wasm, which streaming compilation needs.
    exec python3 -m http.server "$port" --bind 127.0.0.1 --directory "$site"
}

case "${1:-}" in
    build) shift; build "$@" ;;
    serve) shift; serve "$@" ;;
    *)
        echo "usage: scripts/web.sh build [--factors-from DIR] | serve [PORT]" >&2
        exit 2
        ;;
esac
