#!/usr/bin/env bash
# Cross-checks btf-core's reader of Bonn's UBO2003 / ATRIUM archives against btf-extractor's
# (its `Ubo2003` and `AtriumHdr` classes): writes the fixture archives with btf-core, decodes
# them with btf-extractor and stores what it decoded next to them; tests/integration/
# bonn_reference.rs then compares btf-core's decoding with it on every test run (no Python
# there). Needs btf-extractor (the script prints its install line when it is missing) and FreeImage
# (`apt-get install libfreeimage3`, which its HDR reader loads); run it after changing the
# fixtures or the archive reader.
set -euo pipefail
cd "$(dirname "$0")/.."
fixtures=tests/fixtures/bonn
export IMAGEIO_FREEIMAGE_LIB=${IMAGEIO_FREEIMAGE_LIB:-$(ls /usr/lib/*/libfreeimage.so.3 | head -1)}
python3 -c "import btf_extractor" || {
    echo 'btf-extractor is missing: pip install "Cython<3" "numpy<2" poetry-core pybind11 OpenEXR && pip install --no-build-isolation btf-extractor' >&2
    exit 1
}
WRITE_BONN_FIXTURES=1 cargo test --test integration bonn_reference::
python3 scripts/bonn_reference.py "$fixtures"
cargo test --test integration bonn_reference:: -- --nocapture
