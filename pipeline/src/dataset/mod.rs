//! The ISAC UAV Dataset's HDF5 layout (`docs/isac-uav-format.md`), read and written: scenario
//! directories of `<scenario>_<RX>_channel.h5` / `_target.h5` pairs, chunked CFR reading for
//! bounded memory, atomic writing, and errors that name file, dataset, expected and found.

mod error;
pub mod layout;
mod read;
mod scenario;
mod write;

pub use error::DatasetError;
pub(crate) use error::InFile;
pub use layout::{FileKind, ScenarioName};
pub(crate) use read::open_hdf5;
pub use read::{read_trajectory, CfrShape, ChannelFile, Trajectory, DECLARED_SLACK, MAX_EXPANSION};
pub use scenario::{scan_scenarios, ReceiverFiles, Scenario, TRAJECTORY_TOLERANCE};
pub(crate) use write::write_text_attr;
pub use write::{write_target_file, ChannelWriter, EchoTruth, ExtraDataset, ExtraValue, Extras, WriteOptions};
