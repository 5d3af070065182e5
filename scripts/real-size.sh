#!/usr/bin/env bash
# An image BTF at a real size, end to end, every step a command a user runs: a synthetic capture
# (fabric, UTIA 81 x 81 directions at SIZE x SIZE, default 512; made once and kept in
# target/real-size-SIZE/), written out as Bonn distributes UBO2003 (a zip of JPEGs), then
# inspect, pack (from the archive), validate, compress (BC1, BC7, local PCA), sample, and the
# viewer's first frame of the plane under one light from the archive and from the package, each
# with its wall time, peak memory (/usr/bin/time's maximum resident set) and disk. Then
# `cargo bench --bench real_size` on the package: what the renderer keeps resident under its
# budget and what that costs. Figures: docs/benchmarks.md. At 512 it takes over an hour on two
# cores (BC7 alone about 53 minutes; the capture, made once, 4 minutes).
#
#   scripts/real-size.sh [SIZE]
set -euo pipefail
cd "$(dirname "$0")/.."
size="${1:-512}"
work="target/real-size-$size"
mkdir -p "$work"
cargo build --release -q -p atlas-cli -p viewer
cli=target/release/atlas-cli
viewer=target/release/viewer

echo "| step | seconds | peak memory MiB | output on disk MiB |"
echo "|---|---:|---:|---:|"
# step NAME OUTPUT COMMAND...: runs it, prints its row; OUTPUT ("-" for none) is measured after.
step() {
    local name="$1" output="$2"
    shift 2
    /usr/bin/time -f "%e %M" -o "$work/$name.time" "$@" >"$work/$name.log" 2>&1 || {
        echo "$name failed:" >&2
        cat "$work/$name.log" >&2
        exit 1
    }
    read -r seconds kib <"$work/$name.time"
    local disk="-"
    if [ "$output" != "-" ]; then
        disk=$(du -sm "$output" | cut -f1)
    fi
    echo "| $name | $seconds | $((kib / 1024)) | $disk |"
}

if [ ! -d "$work/synth" ]; then
    step "synth (once)" "$work/synth" "$cli" --quiet synth -m fabric --size "$size" -o "$work/synth"
fi
if [ ! -f "$work/capture.zip" ]; then
    step "unpack to a Bonn archive (once)" "$work/capture.zip" "$cli" --quiet unpack --quality 90 -o "$work/capture.zip" "$work/synth"
fi
step "inspect the archive" - "$cli" inspect "$work/capture.zip"
step "pack the archive" "$work/packed" "$cli" --quiet pack --force -o "$work/packed" "$work/capture.zip"
step "validate" - "$cli" --quiet validate "$work/packed"
step "compress bc1" "$work/bc1" "$cli" --quiet compress --method bc1 --force -o "$work/bc1" "$work/packed"
step "compress bc7" "$work/bc7" "$cli" --quiet compress --method bc7 --force -o "$work/bc7" "$work/packed"
step "compress lpca (rank 8, 16 clusters)" "$work/lpca" "$cli" --quiet compress --method lpca --rank 8 --clusters 16 --force -o "$work/lpca" "$work/packed"
step "sample" - "$cli" sample "$work/packed" --light 30,100 --view 27,110 --uv 0.25,0.5
for material in capture.zip packed bc1; do
    step "viewer's first frame, plane, $material" "$work/first-frame-${material%.zip}.png" \
        "$viewer" --scene plane --material "$work/$material" --environment none --light 30,45 \
        --size 1280x720 --screenshot "$work/first-frame-${material%.zip}.png"
done
# Under the default sky an image material is first factorised for the environment.
step "viewer's first frame, plane, packed, under the sky" "$work/first-frame-sky.png" \
    "$viewer" --scene plane --material "$work/packed" --light 30,45 --size 1280x720 \
    --screenshot "$work/first-frame-sky.png"
cat "$work/inspect the archive.log"
cargo bench -q --bench real_size -- "$work/packed"
