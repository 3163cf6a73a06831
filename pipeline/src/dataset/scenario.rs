//! A corpus directory of the ISAC UAV layout: every `<scenario>_<RX>_channel.h5` /
//! `<scenario>_<RX>_target.h5` pair, grouped by scenario (flight) and receiver.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::error::DatasetError;
use super::layout::{self, FileKind};
use super::read::ChannelFile;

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

    /// The receiver names, in order.
    pub fn receiver_names(&self) -> Vec<String> {
        self.receivers.iter().map(|r| r.receiver.clone()).collect()
    }
}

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
