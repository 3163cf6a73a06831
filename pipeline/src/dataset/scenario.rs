//! A corpus directory of the ISAC UAV layout: every `<scenario>_<RX>_channel.h5` /
//! `<scenario>_<RX>_target.h5` pair, grouped by scenario (flight) and receiver.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::error::DatasetError;
use super::layout::{self, FileKind};
use super::read::{read_trajectory, ChannelFile, Trajectory};

/// The two files of one scenario and receiver.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReceiverFiles {
    /// Receiver name, e.g. `VGH0`.
    pub receiver: String,
    /// The channel file.
    pub channel: PathBuf,
    /// The target file.
    pub target: PathBuf,
}

/// One flight: its name and its receivers' files, receivers sorted by name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scenario {
    /// Scenario name, e.g. `1to2_H15_V11`.
    pub name: String,
    /// Files per receiver, sorted by receiver name.
    pub receivers: Vec<ReceiverFiles>,
}

impl Scenario {
    /// Opens every receiver's channel file and checks that all hold the same number of snapshots;
    /// returns the files in receiver order.
    pub fn open_channels(&self) -> Result<Vec<ChannelFile>, DatasetError> {
        let files = self.receivers.iter().map(|r| ChannelFile::open(&r.channel)).collect::<Result<Vec<_>, _>>()?;
        let counts: Vec<usize> = files.iter().map(|f| f.shape().snapshots).collect();
        if counts.windows(2).any(|w| w[0] != w[1]) {
            let details = self
                .receivers
                .iter()
                .zip(&counts)
                .map(|(r, n)| format!("{} has {n}", r.receiver))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(DatasetError::SnapshotMismatch { what: format!("scenario {}", self.name), details });
        }
        Ok(files)
    }

    /// Reads every receiver's target file and checks that all describe the flight's one
    /// trajectory: each file valid on its own ([`read_trajectory`]: matching lengths, finite
    /// values), every file as long as the first receiver's, and every position within
    /// [`TRAJECTORY_TOLERANCE`] (relative) of the first receiver's. Returns the first receiver's
    /// trajectory; an error names the file that disagrees.
    pub fn read_trajectory(&self) -> Result<Trajectory, DatasetError> {
        let (first, rest) = self.receivers.split_first().ok_or_else(|| DatasetError::Scenario {
            path: PathBuf::from(&self.name),
            problem: "the scenario has no receiver".into(),
        })?;
        let reference = read_trajectory(&first.target)?;
        for other in rest {
            let trajectory = read_trajectory(&other.target)?;
            if trajectory.positions.len() != reference.positions.len() {
                return Err(DatasetError::SnapshotMismatch {
                    what: format!("scenario {}", self.name),
                    details: format!(
                        "{} has {} target snapshots, {} has {}",
                        first.target.display(),
                        reference.positions.len(),
                        other.target.display(),
                        trajectory.positions.len()
                    ),
                });
            }
            let apart = |a: &[f64; 3], b: &[f64; 3]| {
                let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
                let diff = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                norm(&diff) > TRAJECTORY_TOLERANCE * norm(a).max(norm(b)).max(1.0)
            };
            let pairs = trajectory.positions.iter().zip(&reference.positions);
            if let Some((snapshot, (found, expected))) = pairs.enumerate().find(|(_, (a, b))| apart(a, b)) {
                return Err(DatasetError::TrajectoryMismatch {
                    file: other.target.clone(),
                    reference: first.target.clone(),
                    snapshot,
                    found: *found,
                    expected: *expected,
                });
            }
        }
        Ok(reference)
    }

    /// The receiver names, in order.
    pub fn receiver_names(&self) -> Vec<String> {
        self.receivers.iter().map(|r| r.receiver.clone()).collect()
    }
}

/// How far apart two receivers' positions of one snapshot may lie, relative to the larger
/// distance from the origin (at least 1 m): 1e-9, rounding in a writer, nothing more.
pub const TRAJECTORY_TOLERANCE: f64 = 1e-9;

/// Lists the scenarios of `dir`, sorted by name; every channel file needs its target file and
/// vice versa. Files whose names do not follow the layout are ignored.
pub fn scan_scenarios(dir: &Path) -> Result<Vec<Scenario>, DatasetError> {
    let io = |source| DatasetError::Io { path: dir.to_path_buf(), source };
    let mut found: BTreeMap<String, BTreeMap<String, [Option<PathBuf>; 2]>> = BTreeMap::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else { continue };
        if name.starts_with('.') {
            continue; // temporary files of an interrupted writer
        }
        let Some((scenario, receiver, kind)) = layout::parse_file_name(name) else { continue };
        let slot = match kind {
            FileKind::Channel => 0,
            FileKind::Target => 1,
        };
        found.entry(scenario).or_default().entry(receiver).or_default()[slot] = Some(path);
    }
    if found.is_empty() {
        return Err(DatasetError::Scenario {
            path: dir.to_path_buf(),
            problem: "no `<scenario>_<RX>_channel.h5` / `_target.h5` files found".into(),
        });
    }
    found
        .into_iter()
        .map(|(name, receivers)| {
            let receivers = receivers
                .into_iter()
                .map(|(receiver, [channel, target])| match (channel, target) {
                    (Some(channel), Some(target)) => Ok(ReceiverFiles { receiver, channel, target }),
                    (Some(present), None) | (None, Some(present)) => Err(DatasetError::Scenario {
                        path: present,
                        problem: "its partner file (channel or target) is missing".into(),
                    }),
                    (None, None) => unreachable!("an entry exists only once a file was seen"),
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Scenario { name, receivers })
        })
        .collect()
}
