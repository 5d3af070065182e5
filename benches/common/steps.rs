//! A benchmark's steps, each run in a child process of the benchmark so that its time is a cold
//! start and its peak memory its own.

/// Runs this benchmark's binary again as `--step NAME ARGS...` and returns what the step
/// printed; panics with its error output when it fails.
pub fn run_step(name: &str, args: &[&std::path::Path]) -> String {
    let exe = std::env::args().next().expect("the benchmark's path");
    let output = std::process::Command::new(exe)
        .args(["--step", name])
        .args(args)
        .output()
        .expect("run a step");
    assert!(
        output.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}
