//! The paper's time-truncated split: per flight, the middle 80% of snapshots train, the first and
//! last 10% test, so that test frames are never neighbours of training frames in time.

use std::ops::Range;

/// The training snapshots of a flight of `snapshots` snapshots: `[n/10, n - n/10)`; the rest test.
pub fn train_range(snapshots: usize) -> Range<usize> {
    let edge = snapshots / 10;
    edge..snapshots - edge
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn middle_eighty_percent_trains() {
        assert_eq!(train_range(100), 10..90);
        assert_eq!(train_range(1005), 100..905);
        assert_eq!(train_range(5), 0..5);
    }
}
