//! How many threads one sample's loops use: the force loop, the Verlet-list rebuild and the step loop
//! of the dynamics split their work into the blocks of [`super::forces::Partition`] and run the blocks
//! on this many threads (the results are the same bits on any number).
//!
//! By default a sample has the threads of the rayon pool it runs in (`RAYON_NUM_THREADS`, or one per
//! core). The samples of an ensemble run side by side, one per thread of the pool, and each of them
//! runs on one thread ([`with_sample_threads`]): the samples fill the cores, and no sample waits on
//! a pool its neighbours keep busy.

use std::cell::Cell;

thread_local! {
    static SAMPLE_THREADS: Cell<Option<usize>> = const { Cell::new(None) };
}

/// The threads a sample's loops run on (module docs).
pub fn sample_threads() -> usize {
    SAMPLE_THREADS
        .with(Cell::get)
        .unwrap_or_else(rayon::current_num_threads)
        .max(1)
}

/// Run `f` with [`sample_threads`] set to `threads` on this thread, then restore the setting.
pub fn with_sample_threads<R>(threads: usize, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<usize>);
    impl Drop for Restore {
        fn drop(&mut self) {
            SAMPLE_THREADS.with(|t| t.set(self.0));
        }
    }
    let _restore = Restore(SAMPLE_THREADS.with(|t| t.replace(Some(threads))));
    f()
}
