#!/usr/bin/env bash
# Runs every fuzz target (fuzz/, cargo-fuzz on the nightly toolchain) for up to SECONDS each
# (default 60) or 1e6 executions, whichever comes first, as many at once as there are cores, and
# prints executions and crashes per target. Not part of CI: `cargo test` replays each target's
# corpus (fuzz/corpus/TARGET) and past crash inputs (fuzz/regressions/TARGET) instead.
#
#   scripts/fuzz.sh [SECONDS]      # FUZZ_RUNS=N changes the execution cap, FUZZ_JOBS the
#                                  # parallelism, FUZZ_TARGETS="a b" runs only those targets
#
# New inputs go to fuzz/target/corpus/TARGET (not committed); crashes to fuzz/artifacts/TARGET:
# fix the bug, then copy the input to fuzz/regressions/TARGET/ so the replay test keeps it.
set -euo pipefail
seconds="${1:-60}"
runs="${FUZZ_RUNS:-1000000}"
jobs="${FUZZ_JOBS:-$(nproc)}"
root="$(cd "$(dirname "$0")/.." && pwd)"
CARGO_FUZZ_VERSION=0.13.2

if ! rustup toolchain list | grep -q '^nightly'; then
    echo "fuzz.sh needs the nightly toolchain (rustup toolchain install nightly)" >&2
    exit 1
fi
if ! cargo fuzz --version 2>/dev/null | grep -q "$CARGO_FUZZ_VERSION"; then
    cargo install cargo-fuzz --locked --version "$CARGO_FUZZ_VERSION"
fi
cd "$root/fuzz"
# No sanitizer (safe Rust; panics, hangs and the memory limit are what is looked for), release
# with debug assertions.
flags=(-O -a -s none)
cargo +nightly fuzz build "${flags[@]}"
mkdir -p target/logs
targets="${FUZZ_TARGETS:-$(cargo +nightly fuzz list)}"

run() {
    local t="$1"
    mkdir -p "target/corpus/$t" "artifacts/$t"
    local before
    before=$(find "artifacts/$t" -type f | wc -l)
    cargo +nightly fuzz run "${flags[@]}" "$t" "target/corpus/$t" "corpus/$t" -- \
        -max_total_time="$seconds" -runs="$runs" -rss_limit_mb=2048 -timeout=10 \
        -print_final_stats=1 >"target/logs/$t.log" 2>&1 || true
    local after
    after=$(find "artifacts/$t" -type f | wc -l)
    local execs
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "target/logs/$t.log" | awk '{print $2}' | tail -1 || true)
    local time
    time=$(grep -o 'Done [0-9]* runs in [0-9]* second' "target/logs/$t.log" | awk '{print $5}' | tail -1 || true)
    # No "Done" line: the run stopped at a crash.
    echo "| $t | ${execs:-?} | ${time:-stopped} | $((after - before)) |" >"target/logs/$t.row"
}

running=0
for t in $targets; do
    run "$t" &
    running=$((running + 1))
    if [ "$running" -ge "$jobs" ]; then
        wait -n || true
        running=$((running - 1))
    fi
done
wait

echo "| target | executions | seconds | new crashes |"
echo "|---|---:|---:|---:|"
crashed=0
for t in $targets; do
    cat "target/logs/$t.row"
    if ! grep -q '| 0 |$' "target/logs/$t.row"; then crashed=1; fi
done
echo "logs: fuzz/target/logs/TARGET.log; crash inputs: fuzz/artifacts/TARGET/"
exit "$crashed"
