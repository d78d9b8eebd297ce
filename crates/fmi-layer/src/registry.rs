//! Handles for the C side: `fmi2Component` values are opaque handles into a process-wide
//! table of live instances, never addresses the FMU dereferences.
//!
//! Why: a master that calls a function with a freed, foreign or garbage component (or
//! frees one twice) must not crash the process. A pointer cannot be checked in general —
//! reading freed memory is undefined behaviour, and a magic number inside freed memory can
//! be overwritten by the allocator or by the next allocation of the same size. A handle
//! is looked up in the table instead: a value that is not a live instance of this FMU is
//! rejected without touching memory. Handles are never reused (a 64-bit counter), so a
//! stale handle cannot alias a newer instance. Every handle also carries a random key
//! drawn once per load of the library: two copies of the library in one process (or one
//! library unloaded and loaded again) have their own tables and counters that start at 0,
//! and without the key their handles would coincide, so that one load would take the
//! other's handles for its own.
//!
//! Each instance sits behind its own mutex. FMI 2.0 allows calls on one instance from
//! several threads one at a time; two calls at the same time (or a logger callback that
//! re-enters the FMU) are a master error, answered with `fmi2Error` by `try_lock` instead
//! of a data race or a deadlock. The table itself is only bookkeeping of which handles
//! are live: instances share no model state.
//!
//! FMU states (`fmi2FMUstate`) are handles from the same counter, owned by their instance
//! (see `Instance::states`), and freed with it.
//!
//! The table's lock is only ever held for a lookup, an insertion or a removal, never
//! during a call into the model or the master. A process that forks while another thread
//! holds it would still hand the child a lock that nobody releases (Python's
//! multiprocessing forks on Linux while worker threads run): [`Table::lock_for_fork`]
//! serves a `pthread_atfork` handler that holds the lock across fork() (see
//! `exports::install_fork_handlers`).

use std::collections::HashMap;
use std::hash::{BuildHasher, Hasher};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, LazyLock, OnceLock, RwLock, RwLockWriteGuard};

/// Handles lie in [BASE, BASE + 2^44): canonical user-space addresses that no allocator
/// hands out in practice, so that a master that (wrongly) dereferences a handle faults at
/// once instead of corrupting memory, and handles are easy to tell apart in a debugger.
const BASE: u64 = 0x5347_0000_0000;
/// Handles are multiples of 16, like the pointers masters are used to.
const SHIFT: u32 = 4;
const COUNTER_BITS: u32 = 40;

static NEXT: AtomicU64 = AtomicU64::new(0);

/// The random key of this load of the library, drawn on first use.
///
/// std's `RandomState` is seeded from the operating system's random source by each copy
/// of std, and every load of this library carries its own; the address of this static
/// (which moves between loads under ASLR) and the time are mixed in too.
fn load_key() -> u64 {
    static KEY: OnceLock<u64> = OnceLock::new();
    *KEY.get_or_init(|| {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_usize(&KEY as *const OnceLock<u64> as usize);
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH);
        h.write_u128(now.map_or(0, |d| d.as_nanos()));
        h.finish()
    })
}

/// A fresh handle value, never handed out before by this load of the library, and (with
/// probability 1 − 2^-40 per live handle) none that another load hands out.
///
/// The counter is scrambled by a multiplication with an odd constant and offset by the
/// load's key (a bijection on 40-bit numbers), so consecutive handles are far apart: a
/// master's off-by-one or stale-plus-offset pointer does not land on a neighbouring live
/// instance.
pub(crate) fn new_handle() -> usize {
    let mask = (1u64 << COUNTER_BITS) - 1;
    // 2^40 handles before the counter would wrap: unreachable in practice; saturate
    // rather than wrap so that a value is never handed out twice.
    let n = NEXT.fetch_add(1, Ordering::Relaxed).min(mask);
    let scrambled = n
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(load_key())
        & mask;
    (BASE + (scrambled << SHIFT)) as usize
}

/// The write lock of a static [`Table`], as [`Table::lock_for_fork`] returns it.
pub(crate) type ForkGuard<T> = RwLockWriteGuard<'static, HashMap<usize, Arc<T>>>;

/// A table of live objects of type `T` by handle (`T` brings its own interior
/// mutability, e.g. a `Mutex`).
pub(crate) struct Table<T> {
    map: LazyLock<RwLock<HashMap<usize, Arc<T>>>>,
}

impl<T> Table<T> {
    pub(crate) const fn new() -> Self {
        Table {
            map: LazyLock::new(|| RwLock::new(HashMap::new())),
        }
    }

    /// Registers `value` under a new handle.
    pub(crate) fn insert(&self, value: T) -> usize {
        let h = new_handle();
        let mut m = self.map.write().unwrap_or_else(|e| e.into_inner());
        m.insert(h, Arc::new(value));
        h
    }

    /// The object behind `handle`, if it is live.
    pub(crate) fn get(&self, handle: usize) -> Option<Arc<T>> {
        let m = self.map.read().unwrap_or_else(|e| e.into_inner());
        m.get(&handle).cloned()
    }

    /// Unregisters `handle`; the object is dropped when the last call using it returns.
    pub(crate) fn remove(&self, handle: usize) -> Option<Arc<T>> {
        let mut m = self.map.write().unwrap_or_else(|e| e.into_inner());
        let v = m.remove(&handle);
        if m.is_empty() {
            // Release the table itself: a master may unload the library (dlclose) once
            // its last instance is freed, and memory owned by a static would be lost.
            *m = HashMap::new();
        }
        v
    }

    /// Takes the table's write lock for a fork: while a `pthread_atfork` prepare handler
    /// holds it, no other thread is inside the table when the process is copied; the
    /// parent and child handlers release it by dropping the guard (in the child the
    /// forking thread, the holder, is the only thread).
    pub(crate) fn lock_for_fork(&'static self) -> ForkGuard<T> {
        self.map.write().unwrap_or_else(|e| e.into_inner())
    }

    /// Number of live objects (tests: no instance is left behind).
    pub(crate) fn len(&self) -> usize {
        self.map.read().unwrap_or_else(|e| e.into_inner()).len()
    }
}

impl<T> Default for Table<T> {
    fn default() -> Self {
        Table::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn handles_are_unique_and_never_reused() {
        let t: Table<Mutex<u32>> = Table::new();
        let a = t.insert(Mutex::new(1));
        let b = t.insert(Mutex::new(2));
        assert_ne!(a, b);
        assert_eq!(a % 16, 0);
        assert!(
            (a as i64 - b as i64).unsigned_abs() > 1 << 20,
            "neighbours far apart"
        );
        assert!(t.remove(a).is_some());
        assert!(t.get(a).is_none(), "removed");
        assert!(t.remove(a).is_none(), "double removal is detected");
        let c = t.insert(Mutex::new(3));
        assert_ne!(c, a, "a freed handle is not handed out again");
        assert_eq!(*t.get(b).unwrap().lock().unwrap(), 2);
        assert!(t.get(0).is_none() && t.get(usize::MAX).is_none());
    }
}
