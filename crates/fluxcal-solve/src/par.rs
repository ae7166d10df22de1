//! Deterministic data parallelism: the samples are cut into chunks of a fixed size ([`CHUNK`]),
//! independent of the number of threads; each chunk is reduced sequentially, in sample order, and
//! the chunks' partial results are returned (and combined by the callers) in chunk order. A fit is
//! therefore bit-for-bit the same with one thread or many, and from run to run.

use std::ops::Range;

use rayon::prelude::*;

/// Samples per parallel chunk. Part of the arithmetic's definition (it sets the order of the
/// sums): changing it changes results in the last bits.
pub(crate) const CHUNK: usize = 4096;

/// `f` over the chunks `[0, CHUNK), [CHUNK, 2 CHUNK), …` of `0..n`, results in chunk order
/// (in parallel on the current rayon pool when there is more than one chunk).
pub(crate) fn map_chunks<T: Send>(n: usize, f: impl Fn(Range<usize>) -> T + Sync) -> Vec<T> {
    let count = n.div_ceil(CHUNK);
    let range = |c: usize| c * CHUNK..((c + 1) * CHUNK).min(n);
    if count <= 1 {
        (0..count).map(|c| f(range(c))).collect()
    } else {
        (0..count).into_par_iter().map(|c| f(range(c))).collect()
    }
}
