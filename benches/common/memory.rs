//! Peak memory of this process (shared by benchmarks and tests that report it).

/// Peak resident memory of this process so far (VmHWM), MiB; NaN where /proc is not Linux's.
pub fn peak_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map_or(f64::NAN, |kib| kib / 1024.0)
}
