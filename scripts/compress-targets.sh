#!/usr/bin/env bash
# The factorisation targets of docs/factorisation.md: synthetic fabric and grass on UTIA 81 x 81
# at 128 and 256 pixels, compressed with atlas-cli compress at several ranks; prints one
# markdown row per run (ratio against raw 8-bit, PSNR against the uncompressed material,
# seconds, throughput, peak memory). Usage: scripts/compress-targets.sh [WORKDIR] [RANKS...]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-target/compress-targets}
shift || true
ranks=${*:-8 16 32}
cargo build --release -p atlas-cli >&2
cli=target/release/atlas-cli
mkdir -p "$work"
echo "| material | size | rank | ratio | PSNR dB | compress s | MiB/s | peak MiB |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|"
for material in fabric grass; do
    for size in 128 256; do
        pkg="$work/$material-$size"
        [ -d "$pkg" ] || "$cli" --quiet synth --material "$material" --layout utia --size "$size" -o "$pkg"
        for rank in $ranks; do
            "$cli" --quiet compress "$pkg" --rank "$rank" -o "$work/$material-$size-k$rank" --force --json |
                python3 -c "import json,sys; r=json.load(sys.stdin); print(f\"| $material | $size | $rank | {r['compression_ratio']:.0f}:1 | {r['psnr_db']:.2f} | {r['compress_seconds']:.1f} | {r['throughput_mib_per_s']:.1f} | {r['peak_memory_mib']:.0f} |\")"
        done
    done
done
