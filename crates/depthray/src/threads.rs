//! Rayon pools of a fixed size, made once per thread count and kept for the process.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use crate::error::{Error, Result};

/// Runs `f` on a rayon pool of `threads` threads (0 = rayon's global pool, all cores).
///
/// Pools are made once per thread count and kept for the process, so that a render does not
/// pay a thread start and cold workers on every call. `f` runs on one of the pool's workers,
/// so the parallel loops inside it start there: each loop started from a thread outside the
/// pool would hand its work over and wait to be woken, which costs a third of a small view
/// (100 views of the Bunny at 64²).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    Ok(match pool(threads)? {
        None => rayon::scope(|_| f()),
        Some(p) => p.install(f),
    })
}

/// The pool of `threads` threads (made on first use and kept), or `None` for rayon's global
/// pool (`threads == 0`).
pub fn pool(threads: usize) -> Result<Option<Arc<rayon::ThreadPool>>> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    if threads == 0 {
        return Ok(None);
    }
    let mut pools = POOLS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(p) = pools.get(&threads) {
        return Ok(Some(p.clone()));
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::arg(format!("cannot start {threads} threads: {e}")))?;
    let p = Arc::new(p);
    pools.insert(threads, p.clone());
    Ok(Some(p))
}
