//! Data parallelism for the core paths (map baking, directory scans, packing): rayon with the
//! `parallel` feature, plain iteration without it. Same results in the same order either way.

#[cfg(feature = "parallel")]
use rayon::prelude::*;

/// `f(i)` for `i` in `0..n`, collected in order.
pub(crate) fn map_range<T: Send>(n: u32, f: impl Fn(u32) -> T + Sync + Send) -> Vec<T> {
    #[cfg(feature = "parallel")]
    return (0..n).into_par_iter().map(f).collect();
    #[cfg(not(feature = "parallel"))]
    return (0..n).map(f).collect();
}

/// `f` of every item, collected in order, or the first error met.
pub(crate) fn try_map<I: Sync, T: Send, E: Send>(
    items: &[I],
    f: impl Fn(&I) -> Result<T, E> + Sync + Send,
) -> Result<Vec<T>, E> {
    #[cfg(feature = "parallel")]
    return items.par_iter().map(f).collect();
    #[cfg(not(feature = "parallel"))]
    return items.iter().map(f).collect();
}
