//! Alignment on the static echo against the simulator without the impairment: a corpus whose
//! receivers' oscillators wander (a residual carrier offset and phase noise, set through a
//! `--realism` file) gives, after `align = static` and the centred clutter filter, the features
//! of the same flights recorded with ideal hardware; without alignment the static echo's residual
//! swamps them. A realism file that is not one fails with its name.

use skysense_dsp::frontend::{AlignKind, ClutterKind, FrontEndConfig};
use skysense_pipeline::features::{write_features, Features};
use skysense_sim::Realism;

use crate::synth::{synth, synth_args};
use crate::util::{seed, tempdir};

/// Relative distance ||a - b|| / ||b|| of the amplitude features (the first third of each
/// `sincos` row) of two features files of the same flights.
fn amplitude_gap(a: &Features, b: &Features) -> f64 {
    let d = a.feature_len;
    let (mut diff, mut norm) = (0.0f64, 0.0f64);
    for (ra, rb) in a.data.chunks_exact(d).zip(b.data.chunks_exact(d)) {
        for (x, y) in ra[..d / 3].iter().zip(&rb[..d / 3]) {
            diff += f64::from(x - y).powi(2);
            norm += f64::from(*y).powi(2);
        }
    }
    (diff / norm).sqrt()
}

#[test]
fn aligning_on_the_static_echo_undoes_an_oscillator_offset() {
    let dir = tempdir();
    let mut realism = Realism::ideal();
    realism.preset = "ideal-with-oscillator-offsets".into();
    realism.impairments.cfo_std_hz = 0.2;
    realism.impairments.phase_noise_rad_per_sqrt_s = 0.01;
    let file = dir.path().join("oscillator.json");
    std::fs::write(&file, serde_json::to_string(&realism).unwrap()).unwrap();
    let corpus_seed = seed(11).to_string();
    let flags = ["--flights", "2", "--seed", &corpus_seed, "--decimate", "64", "--max-snapshots", "300"];
    synth(&dir.path().join("ideal"), &[&flags[..], &["--realism", "ideal"]].concat());
    synth(&dir.path().join("wandering"), &[&flags[..], &["--realism", file.to_str().unwrap()]].concat());
    let manifest = skysense_pipeline::synth::Manifest::read(&dir.path().join("wandering/manifest.json")).unwrap();
    assert_eq!(manifest.corpus.realism, realism, "the manifest records the file's realism");

    let features = |corpus: &str, align: AlignKind| {
        let config = FrontEndConfig { taps: 32, align, clutter: ClutterKind::Centred, ..FrontEndConfig::default() };
        let out = dir.path().join(format!("{corpus}-{}.h5", skysense_dsp::Named::name(align)));
        write_features(&dir.path().join(corpus), &out, &config, None, false).unwrap();
        Features::read(&out).unwrap()
    };
    let ideal = features("ideal", AlignKind::None);
    let ideal_aligned = features("ideal", AlignKind::Static);
    let raw = amplitude_gap(&features("wandering", AlignKind::None), &ideal);
    let wandering_aligned = features("wandering", AlignKind::Static);
    let aligned = amplitude_gap(&wandering_aligned, &ideal);
    let both_aligned = amplitude_gap(&wandering_aligned, &ideal_aligned);
    let alignment_alone = amplitude_gap(&ideal_aligned, &ideal);
    eprintln!(
        "[experiment] amplitude gap to ideal hardware: raw {raw:.3}, aligned {aligned:.3} \
         ({both_aligned:.4} to aligned ideal hardware; alignment alone {alignment_alone:.3})"
    );
    // Measured at seed offsets 0-2: raw 84-351, aligned 0.15-0.20. What stays is the fit's own
    // pull by the UAV's echo and the noise (alignment alone moves ideal hardware's features by
    // 0.12-0.14) and the phase noise inside a clutter window.
    assert!(raw > 10.0, "the offset must matter without alignment: {raw}");
    assert!(aligned < 0.3, "aligned: {aligned}");

    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"preset\": \"x\"}").unwrap();
    let args = synth_args(&dir.path().join("never"), &["--realism", bad.to_str().unwrap()]);
    let err = skysense_pipeline::cli::run(clap::Parser::parse_from(args)).unwrap_err();
    assert!(format!("{err:#}").contains("bad.json"), "{err:#}");
    let args = synth_args(&dir.path().join("never"), &["--realism", "nonsense"]);
    let err = skysense_pipeline::cli::run(clap::Parser::parse_from(args)).unwrap_err();
    assert!(format!("{err:#}").contains("neither a preset"), "{err:#}");
}
