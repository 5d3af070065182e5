#!/usr/bin/env bash
# Cross-checks btf-core's DFMF (.btf) reader and writer against the reference loader of the
# btf-extractor Python package: writes the fixtures with btf-core, decodes them with
# btf-extractor's btf.hh, and stores what it printed next to them. tests/dfmf_reference.rs then
# compares btf-core's decoding with those numbers on every test run (no network needed there).
# Needs curl and a C++ compiler; run it after changing the fixtures or the DFMF code.
set -euo pipefail
cd "$(dirname "$0")/.."
fixtures=tests/fixtures/dfmf
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

url=https://files.pythonhosted.org/packages/77/d5/00f1a2151a63a6fc16a5cbdd1715d95f67ce1f442ccfde2b93d4e1b5c4ac/btf_extractor-1.7.0.tar.gz
curl -sSL "$url" -o "$work/btf_extractor.tar.gz"
echo "$(cat scripts/btf_extractor.sha256)  $work/btf_extractor.tar.gz" | sha256sum -c -
tar xzf "$work/btf_extractor.tar.gz" -C "$work"
g++ -std=c++14 -O1 -mavx2 -mf16c -I "$work/btf_extractor-1.7.0/btf_extractor/c_ext" \
    scripts/dfmf_reference.cpp -o "$work/dfmf_reference"

WRITE_DFMF_FIXTURES=1 cargo test --release --test integration dfmf_reference::
for file in "$fixtures"/*.btf; do
    "$work/dfmf_reference" "$file" > "${file%.btf}.reference.txt"
    echo "decoded $file with btf-extractor: $(grep -c '^texel' "${file%.btf}.reference.txt") texels"
done
cargo test --release --test integration dfmf_reference::
