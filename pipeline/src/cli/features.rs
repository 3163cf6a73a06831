//! `skysense features`: the front end over a corpus directory, into one features file.

use std::path::PathBuf;

use skysense_learn::atomic::AtomicError;

use super::named;
use crate::dataset::DatasetError;
use crate::features::{write_features, FeaturesError};
use crate::localize::PhysicsConfig;
use skysense_dsp::frontend::{AlignKind, ClutterKind, FrontEndConfig, PhaseForm};

/// Arguments of `skysense features`. The CFRs are streamed in chunks of 2,048 snapshots: peak
/// memory is about `base + 3 x 2048 P K 8 B + 256 B x N` for any corpus size (see
/// [`crate::features`], "Memory").
#[derive(Debug, clap::Args)]
pub struct FeaturesArgs {
    /// Corpus directory of `<scenario>_<RX>_channel.h5` / `_target.h5` pairs.
    #[arg(long = "in")]
    pub input: PathBuf,
    /// Output features file (HDF5).
    #[arg(long)]
    pub out: PathBuf,
    /// Delay taps L kept after the IFFT.
    #[arg(long, default_value_t = FrontEndConfig::default().taps)]
    pub taps: usize,
    /// Alignment before the clutter filter: none; static (fit each snapshot's complex gain
    /// against its flight's first snapshot, where the static echo dominates, and divide it out:
    /// a residual carrier offset, phase noise and gain drift otherwise keep the static echo from
    /// cancelling). The physics localizer (`--physics-scene`) aligns alike.
    #[arg(long, value_parser = named::<AlignKind>(), default_value = "none")]
    pub align: AlignKind,
    /// Static-clutter suppression along slow time: none; mean (subtract the mean of the W most
    /// recent snapshots, the current one included: a causal moving-average canceller); diff (first
    /// difference x[n] - x[n-1]; a flight's first snapshot becomes zero); centred (subtract the
    /// mean of the 2 floor(W/2) + 1 snapshots centred on each one: no warm-up at a flight's start).
    #[arg(long, value_parser = named::<ClutterKind>(), default_value = "none")]
    pub clutter: ClutterKind,
    /// Window of the `mean` and `centred` clutter filters, snapshots.
    #[arg(long, default_value_t = FrontEndConfig::default().window)]
    pub window: usize,
    /// Phase as raw angle or as cos/sin.
    #[arg(long, value_parser = named::<PhaseForm>(), default_value = "raw")]
    pub phase: PhaseForm,
    /// A scene file the physics localizer believes (or a shipped scene's name): adds the
    /// `Physics` group (fixes, track, delays, Doppler per snapshot; see the features layout).
    /// Each snapshot costs a global fit (about 0.2 s on 2 cores at the testbed).
    #[arg(long)]
    pub physics_scene: Option<PathBuf>,
    /// Snapshots of the centred moving mean the physics localizer removes (slow-time clutter).
    #[arg(long, default_value_t = PhysicsConfig::default().clutter_window)]
    pub physics_clutter_window: usize,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

impl FeaturesArgs {
    /// The front-end settings these flags ask for.
    pub fn front_end(&self) -> FrontEndConfig {
        FrontEndConfig {
            taps: self.taps,
            align: self.align,
            clutter: self.clutter,
            window: self.window,
            phase: self.phase,
        }
    }
}

/// Runs `skysense features`.
pub fn run(args: &FeaturesArgs) -> anyhow::Result<()> {
    let physics = match &args.physics_scene {
        Some(scene) => Some(PhysicsConfig {
            scene: Some(crate::shipped::resolve(crate::shipped::Kind::Scene, scene)?),
            align: args.align,
            clutter_window: args.physics_clutter_window,
            ..PhysicsConfig::default()
        }),
        None => None,
    };
    let summary =
        write_features(&args.input, &args.out, &args.front_end(), physics.as_ref(), args.force).map_err(|e| {
            if matches!(&e, FeaturesError::Dataset(DatasetError::Atomic(AtomicError::Exists { .. }))) {
                anyhow::anyhow!("{e} (pass --force to replace it)")
            } else {
                e.into()
            }
        })?;
    println!(
        "wrote {}: {} receivers ({}), {} flights, {} snapshots, d = {}",
        summary.path.display(),
        summary.receivers.len(),
        summary.receivers.join(", "),
        summary.flights.len(),
        summary.snapshots,
        summary.feature_len
    );
    Ok(())
}
