//! Rayon pools of a fixed size, made on first use and kept for the process: each call leases
//! one for as long as it runs, so that calls from several threads at once (Python threads
//! rendering views of a shared scene, each at one thread) run side by side rather than queue
//! for one pool.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use crate::error::{Error, Result};

/// Runs `f` on a rayon pool of `threads` threads (0 = rayon's global pool, all cores),
/// leased for the call ([`lease`]).
///
/// `f` runs on one of the pool's workers, so the parallel loops inside it start there: each
/// loop started from a thread outside the pool would hand its work over and wait to be
/// woken, which costs a third of a small view (100 views of the Bunny at 64²).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    Ok(lease(threads)?.install(f))
}

/// A pool of a fixed number of threads held by one call, or rayon's global pool; a held pool
/// goes back to the idle ones when the lease is dropped.
pub struct Lease {
    pool: Option<rayon::ThreadPool>,
}

/// Idle pools by thread count.
fn idle() -> &'static Mutex<HashMap<usize, Vec<rayon::ThreadPool>>> {
    static IDLE: OnceLock<Mutex<HashMap<usize, Vec<rayon::ThreadPool>>>> = OnceLock::new();
    IDLE.get_or_init(Default::default)
}

/// A pool of `threads` threads for one call (0: rayon's global pool, shared by every call):
/// an idle one, or a new one when every pool of that size is in use. Pools are kept for the
/// process, so that a render does not pay a thread start and cold workers on every call; a
/// process keeps as many of a size as calls of that size ever ran at once.
pub fn lease(threads: usize) -> Result<Lease> {
    if threads == 0 {
        return Ok(Lease { pool: None });
    }
    let reused = idle()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get_mut(&threads)
        .and_then(Vec::pop);
    let pool = match reused {
        Some(p) => p,
        None => rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::arg(format!("cannot start {threads} threads: {e}")))?,
    };
    Ok(Lease { pool: Some(pool) })
}

impl Lease {
    /// Runs `f` on one of the pool's workers.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            None => rayon::scope(|_| f()),
            Some(p) => p.install(f),
        }
    }

    /// `rayon::in_place_scope` on the pool: `f` runs on this thread, and what it spawns on
    /// the pool's workers.
    pub fn in_place_scope<'s, R>(&self, f: impl FnOnce(&rayon::Scope<'s>) -> R) -> R {
        match &self.pool {
            None => rayon::in_place_scope(f),
            Some(p) => p.in_place_scope(f),
        }
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        if let Some(p) = self.pool.take() {
            idle()
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .entry(p.current_num_threads())
                .or_default()
                .push(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calls_at_once_get_pools_of_their_own_and_pools_are_reused() {
        // A thread count no other test uses: the idle pools are the process's.
        const N: usize = 7;
        let idle_n = || idle().lock().unwrap().get(&N).map_or(0, Vec::len);
        let a = lease(N).unwrap();
        let b = lease(N).unwrap();
        assert_eq!(a.install(rayon::current_num_threads), N);
        assert_eq!(b.install(rayon::current_num_threads), N);
        drop(a);
        drop(b);
        assert_eq!(idle_n(), 2);
        let c = lease(N).unwrap();
        assert_eq!(idle_n(), 1, "an idle pool is reused");
        assert_eq!(c.install(rayon::current_num_threads), N);
        drop(c);
        assert_eq!(lease(0).unwrap().install(|| 1 + 1), 2);
    }

    /// Two calls at one thread each run at once: the first holds its pool's only worker until
    /// the second has run, which a shared pool would make wait.
    #[test]
    fn calls_at_one_thread_each_run_side_by_side() {
        let (a, b) = (lease(1).unwrap(), lease(1).unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        let met = std::thread::scope(|s| {
            let first = s.spawn(|| {
                a.install(move || rx.recv_timeout(std::time::Duration::from_secs(20)).is_ok())
            });
            b.install(|| tx.send(()).unwrap());
            first.join().unwrap()
        });
        assert!(met, "the second call waited for the first");
    }
}
