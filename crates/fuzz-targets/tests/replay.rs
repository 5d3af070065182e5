//! Every fuzz target's corpus (`fuzz/corpus/TARGET/`) and every past crash input
//! (`fuzz/regressions/TARGET/`) through the target's body on stable: a crash the fuzzer found
//! and that was fixed stays fixed. Every target must have a corpus.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking"
)]

use std::path::Path;

#[test]
fn every_corpus_and_past_crash_replays_cleanly() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    for (name, body) in fuzz_targets::TARGETS {
        let mut replayed = 0;
        for kind in ["corpus", "regressions"] {
            let Ok(entries) = std::fs::read_dir(fuzz.join(kind).join(name)) else {
                continue;
            };
            for entry in entries.flatten() {
                let bytes = std::fs::read(entry.path()).unwrap();
                let outcome = std::panic::catch_unwind(|| body(&bytes));
                assert!(outcome.is_ok(), "{name}: {} panics", entry.path().display());
                replayed += 1;
            }
        }
        assert!(replayed > 0, "{name}: no corpus under fuzz/corpus/{name}");
        eprintln!("{name}: {replayed} inputs replayed");
    }
}
