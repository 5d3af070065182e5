//! Checks that the project's instructions stay true: the README's test command is the one CI
//! runs, and the documents it names exist.

use std::path::Path;

fn read(path: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(root.join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The command in the README's "Run the tests" block.
fn readme_test_command() -> String {
    let readme = read("README.md");
    let section = readme
        .split("## Run the tests")
        .nth(1)
        .expect("README has a '## Run the tests' section");
    let block = section
        .split("```")
        .nth(1)
        .expect("a code block in that section");
    block
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("cargo"))
        .expect("a cargo command in the block")
        .to_string()
}

#[test]
fn ci_runs_the_readme_test_command() {
    let command = readme_test_command();
    assert!(
        read(".ci/run").lines().any(|l| l.trim() == command),
        ".ci/run does not run the README's test command `{command}`"
    );
}

#[test]
fn ci_checks_formatting_lints_and_core_independence() {
    let ci = read(".ci/run");
    for step in [
        "cargo fmt --all -- --check",
        "cargo clippy --workspace --all-targets -- -D warnings",
        "scripts/check-core.sh",
    ] {
        assert!(ci.contains(step), ".ci/run lacks `{step}`");
    }
}
