//! The Sionna-like arrays of `skysense paths --json`, checked against the geometry by another
//! route: angles recomputed from the vertices and station positions, delays from the summed
//! leg lengths, and the layout (depth-major, padded) of interactions and vertices.

use std::f64::consts::PI;

use skysense_sim::math::SPEED_OF_LIGHT;
use skysense_sim::paths::sionna::InteractionType;
use skysense_sim::{Scene, Simulator, SionnaPaths, TargetState, Vec3};

use crate::util::scenes_dir;

#[test]
fn arrays_match_the_geometry_of_every_path() {
    let scene = Scene::from_file(scenes_dir().join("sionna-example/scene.toml")).unwrap();
    let sim = Simulator::new(&scene);
    let state = TargetState { position: Vec3::new(10.0, 35.0, 25.0), velocity: Vec3::new(3.0, -4.0, 1.0) };
    let out = SionnaPaths::new(&sim, &state);
    assert_eq!(out.receivers.len(), 2);
    assert_eq!(out.frequency_hz, 3.75e9);
    let tx = Vec3::from_array(out.transmitter.position);
    let mut depth_seen = 0;
    for (rx_index, r) in out.receivers.iter().enumerate() {
        let rx = Vec3::from_array(r.position);
        let paths = sim.paths(rx_index, &state);
        let n = paths.len();
        assert!(n > 3);
        for array in [&r.tau, &r.doppler, &r.theta_t, &r.phi_t, &r.theta_r, &r.phi_r] {
            assert_eq!(array.len(), n);
        }
        assert_eq!(
            (r.a.len(), r.kind.len(), r.interactions.len(), r.vertices.len()),
            (n, n, out.max_depth, out.max_depth)
        );
        assert!(r.interactions.iter().all(|d| d.len() == n) && r.vertices.iter().all(|d| d.len() == n));
        for (p, path) in paths.iter().enumerate() {
            let points: Vec<Vec3> = (0..out.max_depth)
                .take_while(|&d| !matches!(r.interactions[d][p], InteractionType::None | InteractionType::Los))
                .map(|d| Vec3::from_array(r.vertices[d][p]))
                .collect();
            depth_seen = depth_seen.max(points.len());
            for d in points.len()..out.max_depth {
                let padding = if d == 0 && r.kind[p] == "los" { InteractionType::Los } else { InteractionType::None };
                assert_eq!((r.interactions[d][p], r.vertices[d][p]), (padding, [0.0; 3]), "path {p} depth {d}");
            }
            let chain: Vec<Vec3> = std::iter::once(tx).chain(points.iter().copied()).chain([rx]).collect();
            let length: f64 = chain.windows(2).map(|w| (w[1] - w[0]).length()).sum();
            assert!((r.tau[p] * SPEED_OF_LIGHT - length).abs() < 1e-9 * length, "path {p}");
            // Zenith from +z, azimuth from +x; arrival points from the Rx back along the path.
            let zenith_azimuth = |v: Vec3| {
                let u = v.normalize();
                (u.z.acos(), u.y.atan2(u.x))
            };
            let (theta_t, phi_t) = zenith_azimuth(chain[1] - tx);
            let (theta_r, phi_r) = zenith_azimuth(chain[chain.len() - 2] - rx);
            for (got, want) in
                [(r.theta_t[p], theta_t), (r.phi_t[p], phi_t), (r.theta_r[p], theta_r), (r.phi_r[p], phi_r)]
            {
                assert!((got - want).abs() < 1e-9, "path {p}: {got} vs {want}");
            }
            assert_eq!(r.a[p], [path.gain.re, path.gain.im]);
            assert_eq!(r.doppler[p], path.doppler_hz);
            let hits_target = (0..points.len()).any(|d| r.interactions[d][p] == InteractionType::Target);
            assert_eq!(hits_target, r.kind[p].contains("target"), "path {p}");
        }
        let los = r.kind.iter().position(|k| k == "los").expect("line of sight");
        assert!((r.theta_t[los] + r.theta_r[los] - PI).abs() < 1e-12);
        assert!(((r.phi_t[los] - r.phi_r[los]).abs() - PI).abs() < 1e-12);
    }
    assert_eq!(depth_seen, out.max_depth);
}
