//! `--shard i/n`: a disjoint, deterministic part of a corpus. Shard i of n (0 <= i < n) owns the
//! flights whose index is i modulo n, so the n shards together hold exactly the flights of one
//! unsharded run, and every flight's bytes come from its own seed wherever it runs. The index
//! is 0-based, like a Kubernetes indexed job's `JOB_COMPLETION_INDEX` or a Slurm array started
//! at 0 (`--array=0-3`).

use serde::{Deserialize, Serialize};

/// Shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// 0-based index, below `count`.
    pub index: usize,
    /// Number of shards, at least 1.
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 0, count: 1 }
    }
}

impl Shard {
    /// Whether flight `flight` belongs to this shard.
    pub fn owns(&self, flight: usize) -> bool {
        flight % self.count == self.index
    }

    /// The manifest's file name: `manifest.json` for a whole corpus, else
    /// `manifest-shard-<i>-of-<n>.json` (so shards may share one output folder).
    pub fn manifest_name(&self) -> String {
        if self.count == 1 {
            "manifest.json".into()
        } else {
            format!("manifest-shard-{}-of-{}.json", self.index, self.count)
        }
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Shard, String> {
        let wrong = || format!("shard `{text}`: expected `i/n` with 0 <= i < n, e.g. `0/4`");
        let (i, n) = text.split_once('/').ok_or_else(wrong)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| wrong())?, n.trim().parse().map_err(|_| wrong())?);
        if count == 0 || index >= count {
            return Err(wrong());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_flights_and_bad_forms_are_rejected() {
        let shards: Vec<Shard> = (0..4).map(|i| format!("{i}/4").parse().unwrap()).collect();
        for flight in 0..24 {
            assert_eq!(shards.iter().filter(|s| s.owns(flight)).count(), 1);
        }
        for bad in ["4/4", "1", "a/2", "0/0", "-1/3"] {
            assert!(bad.parse::<Shard>().unwrap_err().contains("expected `i/n`"), "{bad}");
        }
        assert_eq!(shards[2].manifest_name(), "manifest-shard-2-of-4.json");
        assert_eq!(Shard::default().manifest_name(), "manifest.json");
    }
}
