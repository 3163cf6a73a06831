//! Names of the ISAC UAV layout (`docs/isac-uav-format.md`): dataset paths, file names, scenario
//! names.

/// CFR, complex (N, N_tx, N_rx, K) as a compound of `r`/`i`.
pub const CFR: &str = "Channel/FrequencyResponses/Data";
/// Bistatic delay of the UAV echo in seconds, (N, 1).
pub const DELAY: &str = "TargetParameters/Delay/Data";
/// Doppler shift of the UAV echo in Hz, (N, 1).
pub const DOPPLER: &str = "TargetParameters/Doppler/Data";
/// Transmit antenna position in metres, (1, 3) or with extra unit axes.
pub const POSITION_TX: &str = "AntennaPositions/PositionTx/Data";
/// Receive antenna position in metres, (1, 3) or with extra unit axes.
pub const POSITION_RX: &str = "AntennaPositions/PositionRx/Data";
/// UAV positions in metres, (N, 1, 3) or (N, 3).
pub const POSITIONS: &str = "Positions/Data";
/// UAV velocities in m/s, same shape as positions.
pub const VELOCITIES: &str = "Velocities/Data";
/// UAV accelerations in m/s^2, same shape as positions.
pub const ACCELERATIONS: &str = "Accelerations/Data";
/// Group of simulator-only extras, ignored by readers of the real data.
pub const SIMULATION: &str = "Simulation";
/// Attribute (on the root of both files) with the snapshot interval in seconds, written by our
/// simulator; the real data's timestamp attributes are undocumented, so readers fall back to
/// [`DEFAULT_SNAPSHOT_INTERVAL_S`].
pub const SNAPSHOT_INTERVAL_ATTR: &str = "skysense_snapshot_interval_s";
/// The testbed's snapshot interval: 20 OFDM symbols of 16 us, in seconds.
pub const DEFAULT_SNAPSHOT_INTERVAL_S: f64 = 320e-6;

/// Which of the two files of a scenario and receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FileKind {
    /// `<scenario>_<RX>_channel.h5`: CFR, delay/Doppler truth, antenna positions.
    Channel,
    /// `<scenario>_<RX>_target.h5`: UAV positions, velocities, accelerations.
    Target,
}

impl FileKind {
    /// The file-name suffix of this kind, e.g. `_channel.h5`.
    pub fn suffix(self) -> &'static str {
        match self {
            FileKind::Channel => "_channel.h5",
            FileKind::Target => "_target.h5",
        }
    }
}

/// The file name of `kind` for a scenario and receiver: `<scenario>_<RX>_channel.h5`.
pub fn file_name(scenario: &str, receiver: &str, kind: FileKind) -> String {
    format!("{scenario}_{receiver}{}", kind.suffix())
}

/// Splits a file name `<scenario>_<RX>_<kind>.h5` into scenario, receiver and kind; the receiver
/// is the last `_`-separated word before the kind, so scenario names may contain underscores.
pub fn parse_file_name(name: &str) -> Option<(String, String, FileKind)> {
    let (stem, kind) = [FileKind::Channel, FileKind::Target]
        .into_iter()
        .find_map(|kind| name.strip_suffix(kind.suffix()).map(|stem| (stem, kind)))?;
    let (scenario, receiver) = stem.rsplit_once('_')?;
    (!scenario.is_empty() && !receiver.is_empty()).then(|| (scenario.to_string(), receiver.to_string(), kind))
}

/// The parts of a dataset scenario name `<a>to<b>_H<height m>_V<max speed m/s>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioName {
    /// Start waypoint (0..9).
    pub from: u32,
    /// End waypoint (0..9).
    pub to: u32,
    /// Flight height in metres.
    pub height_m: f64,
    /// Maximum speed in m/s.
    pub max_speed_mps: f64,
}

impl ScenarioName {
    /// Parses `1to2_H15_V11`; `None` for names of another form (synthetic corpora may use any).
    pub fn parse(name: &str) -> Option<Self> {
        let mut parts = name.split('_');
        let (from, to) = parts.next()?.split_once("to")?;
        let height = parts.next()?.strip_prefix('H')?;
        let speed = parts.next()?.strip_prefix('V')?;
        if parts.next().is_some() {
            return None;
        }
        Some(Self {
            from: from.parse().ok()?,
            to: to.parse().ok()?,
            height_m: height.parse().ok()?,
            max_speed_mps: speed.parse().ok()?,
        })
    }
}

impl std::fmt::Display for ScenarioName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}to{}_H{}_V{}", self.from, self.to, self.height_m, self.max_speed_mps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_split_into_scenario_receiver_and_kind() {
        assert_eq!(
            parse_file_name("1to2_H15_V11_VGH0_channel.h5"),
            Some(("1to2_H15_V11".into(), "VGH0".into(), FileKind::Channel))
        );
        assert_eq!(parse_file_name("a_b_VGH2_target.h5"), Some(("a_b".into(), "VGH2".into(), FileKind::Target)));
        assert_eq!(parse_file_name("VGH0_channel.h5"), None);
        assert_eq!(parse_file_name("notes.txt"), None);
        let name = ScenarioName::parse("1to2_H15_V11").unwrap();
        assert_eq!((name.from, name.to, name.height_m, name.max_speed_mps), (1, 2, 15.0, 11.0));
        assert_eq!(name.to_string(), "1to2_H15_V11");
        assert_eq!(ScenarioName::parse("hover_H15"), None);
    }
}
