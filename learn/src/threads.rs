//! libtorch's intra-op thread count: process-global state, set once per process.
//!
//! `tch::set_num_threads` changes a pool that every thread of the process shares, and 1 and 2
//! threads do not give bit-identical weights (reductions split differently). So the count is set
//! in one place: [`set_torch_threads`] sets it the first time and afterwards only accepts the same
//! count; a caller that needs another count runs in a child process.

use std::sync::OnceLock;

/// The count this process chose, once chosen.
static CHOSEN: OnceLock<usize> = OnceLock::new();

/// libtorch's thread count was asked to change after it was set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ThreadsError {
    /// A second, different count was asked for.
    #[error("libtorch's thread count is {chosen} in this process; {asked} was asked for (a process sets it once: run another count in a child process)")]
    AlreadySet {
        /// The count set first.
        chosen: usize,
        /// The count asked for now.
        asked: usize,
    },
    /// Something changed the count behind this module's back (a direct `tch::set_num_threads`).
    #[error("libtorch's thread count was set to {chosen} once, but libtorch now runs {found}")]
    ChangedElsewhere {
        /// The count set through [`set_torch_threads`].
        chosen: usize,
        /// What libtorch reports now.
        found: usize,
    },
    /// Zero threads.
    #[error("libtorch needs at least one thread")]
    Zero,
}

/// Sets libtorch's intra-op thread count to `threads` the first time it is called in a process;
/// later calls succeed only with the same count (and while libtorch still runs it).
pub fn set_torch_threads(threads: usize) -> Result<(), ThreadsError> {
    if threads == 0 {
        return Err(ThreadsError::Zero);
    }
    let chosen = *CHOSEN.get_or_init(|| {
        tch::set_num_threads(threads as i32);
        threads
    });
    if chosen != threads {
        return Err(ThreadsError::AlreadySet { chosen, asked: threads });
    }
    let found = tch::get_num_threads().max(0) as usize;
    if found != chosen {
        return Err(ThreadsError::ChangedElsewhere { chosen, found });
    }
    Ok(())
}

/// The count set by [`set_torch_threads`], if it ran in this process.
pub fn torch_threads() -> Option<usize> {
    CHOSEN.get().copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One test only: the count is process-global, and unit tests share a process.
    #[test]
    fn the_first_count_stays_and_another_is_refused() {
        assert_eq!(set_torch_threads(0), Err(ThreadsError::Zero));
        set_torch_threads(1).unwrap();
        assert_eq!(tch::get_num_threads(), 1);
        set_torch_threads(1).unwrap();
        assert_eq!(set_torch_threads(2), Err(ThreadsError::AlreadySet { chosen: 1, asked: 2 }));
        assert_eq!(torch_threads(), Some(1));
        tch::set_num_threads(2);
        assert_eq!(set_torch_threads(1), Err(ThreadsError::ChangedElsewhere { chosen: 1, found: 2 }));
        tch::set_num_threads(1);
    }
}
