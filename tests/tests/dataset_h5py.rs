//! Our reader against files written by h5py in every stored form of the format note, bit for bit;
//! our writer read back by h5py with the dataset's own snippet, and by our reader.

use num_complex::Complex32;
use skysense_pipeline::dataset::{
    read_trajectory, scan_scenarios, write_target_file, CfrShape, ChannelFile, ChannelWriter, EchoTruth, ExtraDataset,
    ExtraValue, Extras, Trajectory, WriteOptions,
};

use crate::util::{read_f32, read_f64, run_python, tempdir, write_fixtures};

fn check_form(form: &str) {
    let dir = tempdir();
    let (n, k) = (300, 64);
    write_fixtures(dir.path(), form, n, k, &[]);
    let scenarios = scan_scenarios(dir.path()).unwrap();
    assert_eq!(scenarios.len(), 1, "{form}");
    assert_eq!(scenarios[0].name, "1to2_H15_V11");
    assert_eq!(scenarios[0].receiver_names(), ["VGH0", "VGH1"]);
    let channels = scenarios[0].open_channels().unwrap();
    for (files, channel) in scenarios[0].receivers.iter().zip(&channels) {
        let rx = &files.receiver;
        assert_eq!(channel.shape(), CfrShape { snapshots: n, tx_ports: 1, rx_ports: 1, subcarriers: k }, "{form}");
        // Two chunks with a ragged end: chunked reading must stitch exactly.
        let mut cfr = channel.read_cfr(0..128).unwrap();
        cfr.extend(channel.read_cfr(128..n).unwrap());
        let expected = read_f32(&dir.path().join(format!("expected_cfr_{rx}.bin")));
        let got: Vec<u32> = cfr.iter().flat_map(|c| [c.re.to_bits(), c.im.to_bits()]).collect();
        let want: Vec<u32> = expected.iter().map(|v| v.to_bits()).collect();
        assert!(got == want, "{form} {rx}: CFR differs from numpy's bits");
        assert_eq!(channel.delays().unwrap(), read_f64(&dir.path().join(format!("expected_delay_{rx}.bin"))), "{form}");
        assert_eq!(channel.dopplers().unwrap().len(), n);
        assert_eq!(
            channel.rx_position().unwrap().to_vec(),
            read_f64(&dir.path().join(format!("expected_rx_{rx}.bin")))
        );
        assert_eq!(channel.tx_position().unwrap(), [-125.0, 1240.0, 16.0]);
        assert_eq!(channel.snapshot_interval_s(), 320e-6, "undocumented timestamps fall back to 320 us");
    }
    let trajectory = read_trajectory(&scenarios[0].receivers[0].target).unwrap();
    let flat: Vec<f64> = trajectory.positions.iter().flatten().copied().collect();
    assert!(
        flat.iter().zip(read_f64(&dir.path().join("expected_positions.bin"))).all(|(a, b)| a.to_bits() == b.to_bits()),
        "{form}: positions"
    );
    let flat: Vec<f64> = trajectory.velocities.iter().flatten().copied().collect();
    assert_eq!(flat, read_f64(&dir.path().join("expected_velocities.bin")), "{form}: velocities");
}

#[test]
fn reads_canonical_h5py_files_bit_exactly() {
    check_form("canonical");
}

#[test]
fn reads_squeezed_shapes() {
    check_form("squeezed");
}

#[test]
fn reads_complex128_compounds_as_complex64() {
    check_form("complex128");
}

#[test]
fn reads_real_imag_compounds_and_position_compounds() {
    check_form("realimag");
    check_form("realimag64");
}

fn sample_cfr(n: usize, k: usize) -> Vec<Complex32> {
    (0..n * k).map(|i| Complex32::new((i as f32 * 0.731).sin() * 1e-3, (i as f32 * 0.173).cos() * 1e-3)).collect()
}

#[test]
fn our_writer_round_trips_through_h5py_and_our_reader() {
    let dir = tempdir();
    let (n, k) = (90, 32);
    let cfr = sample_cfr(n, k);
    let delays: Vec<f64> = (0..n).map(|i| 1e-7 + i as f64 * 1e-10).collect();
    let dopplers: Vec<f64> = (0..n).map(|i| i as f64 - 40.0).collect();
    let extras = Extras {
        attributes: vec![
            ("scene".into(), ExtraValue::Text("open-field".into())),
            ("seed".into(), ExtraValue::Number(7.0)),
        ],
        datasets: vec![ExtraDataset {
            name: "Snr/Data".into(),
            shape: vec![n],
            values: (0..n).map(|i| i as f64).collect(),
        }],
    };
    let channel_path = dir.path().join("s_VGH0_channel.h5");
    let options = WriteOptions { chunk_snapshots: 16, deflate: Some(4), overwrite: false };
    let mut writer = ChannelWriter::create(
        &channel_path,
        CfrShape { snapshots: n, tx_ports: 1, rx_ports: 1, subcarriers: k },
        640e-6,
        &options,
    )
    .unwrap();
    writer.append(&cfr[..40 * k]).unwrap();
    writer.append(&cfr[40 * k..]).unwrap();
    writer
        .finish(EchoTruth { delays: &delays, dopplers: &dopplers }, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], &extras)
        .unwrap();
    let trajectory = Trajectory {
        positions: (0..n).map(|i| [i as f64, 2.0 * i as f64, 15.0]).collect(),
        velocities: vec![[1.0, 2.0, 0.0]; n],
        accelerations: vec![[0.0; 3]; n],
        snapshot_interval_s: 640e-6,
    };
    let target_path = dir.path().join("s_VGH0_target.h5");
    write_target_file(&target_path, &trajectory, &Extras::default(), &options).unwrap();

    // Ours -> ours.
    let channel = ChannelFile::open(&channel_path).unwrap();
    assert_eq!(channel.read_cfr(0..n).unwrap(), cfr);
    assert_eq!(channel.delays().unwrap(), delays);
    assert_eq!(channel.dopplers().unwrap(), dopplers);
    assert_eq!(channel.snapshot_interval_s(), 640e-6);
    assert_eq!(read_trajectory(&target_path).unwrap(), trajectory);

    // Ours -> the dataset's own h5py snippet.
    let script = r#"
import sys, numpy as np, h5py
with h5py.File(sys.argv[1], "r") as f:
    H = np.array(f["Channel/FrequencyResponses/Data"]).view(np.complex64).squeeze()
    d = np.array(f["TargetParameters/Delay/Data"]).squeeze()
    rx = np.array(f["AntennaPositions/PositionRx/Data"]).squeeze()
    sim = f["Simulation"]
    t = f["Channel/FrequencyResponses/Data"].id.get_type()
    members = [t.get_member_name(i).decode() for i in range(t.get_nmembers())]
    print(H.shape, H.dtype, members, f["Channel/FrequencyResponses/Data"].compression)
    print(sim.attrs["scene"], sim.attrs["seed"], np.array(sim["Snr/Data"]).sum())
    H.astype("<c8").tofile(sys.argv[3]); d.astype("<f8").tofile(sys.argv[3] + ".delay")
with h5py.File(sys.argv[2], "r") as f:
    p = np.array(f["Positions/Data"]).view(np.float64).squeeze()
    print(p.shape, p[-1].tolist(), rx.tolist())
"#;
    let bin = dir.path().join("h.bin");
    let out =
        run_python(script, &[channel_path.to_str().unwrap(), target_path.to_str().unwrap(), bin.to_str().unwrap()]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], format!("({n}, {k}) complex64 ['r', 'i'] gzip"));
    assert_eq!(lines[1], format!("open-field 7.0 {}.0", (0..n).sum::<usize>()));
    assert_eq!(lines[2], format!("({n}, 3) [{}.0, {}.0, 15.0] [4.0, 5.0, 6.0]", n - 1, 2 * (n - 1)));
    let from_h5py = read_f32(&bin);
    let ours: Vec<f32> = cfr.iter().flat_map(|c| [c.re, c.im]).collect();
    assert_eq!(from_h5py, ours);
    assert_eq!(read_f64(&dir.path().join("h.bin.delay")), delays);
}

#[test]
fn existing_files_are_kept_unless_overwrite_is_asked() {
    let dir = tempdir();
    let path = dir.path().join("s_VGH0_channel.h5");
    std::fs::write(&path, b"user data").unwrap();
    let shape = CfrShape { snapshots: 2, tx_ports: 1, rx_ports: 1, subcarriers: 4 };
    let err = ChannelWriter::create(&path, shape, 320e-6, &WriteOptions::default()).unwrap_err();
    assert!(err.to_string().contains("already exists"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), b"user data");
    // An unfinished writer leaves neither a final nor a temporary file.
    let fresh = dir.path().join("t_VGH0_channel.h5");
    let mut writer = ChannelWriter::create(&fresh, shape, 320e-6, &WriteOptions::default()).unwrap();
    writer.append(&sample_cfr(1, 4)).unwrap();
    let err = writer
        .finish(EchoTruth { delays: &[0.0; 2], dopplers: &[0.0; 2] }, [0.0; 3], [0.0; 3], &Extras::default())
        .unwrap_err();
    assert!(err.to_string().contains("CFR written 1"), "{err}");
    let names: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["s_VGH0_channel.h5"]);
}
