//! Specular reflections against the image-method closed form; occlusion; reciprocity.

use num_complex::Complex64;
use skysense_sim::{Path, PathKind, Simulator, Vec3};

use crate::util::{parse, rel};

const C: f64 = 299_792_458.0;

/// No ground, Tx and Rx at one height, a concrete wall whose face x = 20 looks at them;
/// `extra` adds buildings; `order` is the reflection order.
fn wall_scene(extra: &str, order: usize) -> String {
    format!(
        r#"name = "wall"
[radio]
carrier_hz = 3.75e9
subcarrier_spacing_hz = 62.5e3
num_subcarriers = 64
snapshot_interval_s = 320e-6
reflection_order = {order}
[[buildings]]
shape = "box"
name = "wall"
material = "concrete"
min = [20.0, -50.0, 0.0]
max = [21.0, 50.0, 30.0]
{extra}
[transmitter]
name = "Tx"
position = [0.0, 0.0, 10.0]
[[receivers]]
name = "RX0"
position = [5.0, 8.0, 10.0]
[target]
rcs_m2 = 0.01
[noise]
model = "none"
[flight]
min = [-10.0, -10.0, 5.0]
max = [10.0, 10.0, 20.0]
"#
    )
}

fn order_one(paths: &[Path]) -> Vec<&Path> {
    paths.iter().filter(|p| p.kind == PathKind::Reflection { order: 1 }).collect()
}

#[test]
fn single_wall_reflection_matches_the_image_method() {
    let scene = parse(&wall_scene("", 1)).unwrap();
    let sim = Simulator::new(&scene);
    let (tx, rx) = (Vec3::new(0.0, 0.0, 10.0), Vec3::new(5.0, 8.0, 10.0));
    let image = Vec3::new(40.0, 0.0, 10.0);
    let length = (image - rx).length();
    let lambda = C / 3.75e9;
    // Horizontal plane of incidence, vertical polarization: the TE coefficient.
    let eta = skysense_sim::Material::Itu(skysense_sim::material::ItuMaterial::Concrete).complex_permittivity(3.75e9);
    let cos = (20.0 + 15.0) / length;
    let root = (eta - (1.0 - cos * cos)).sqrt();
    let gamma = (cos - root) / (cos + root);
    let expected = gamma
        * Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * length / lambda)
        * (lambda / (4.0 * std::f64::consts::PI * length));

    let paths = sim.static_paths(0);
    assert_eq!(paths.len(), 2, "{paths:?}");
    let reflected = order_one(paths);
    assert_eq!(reflected.len(), 1);
    let path = reflected[0];
    assert!((path.delay_s - length / C).abs() < 1e-15);
    assert!((path.gain - expected).norm() / expected.norm() < 1e-9);
    let q = path.interactions[0].point;
    let t = (image.x - 20.0) / (image.x - rx.x);
    assert!((q - (image + (rx - image) * t)).length() < 1e-9);
    assert!((path.departure - (q - tx).normalize()).length() < 1e-12);
    assert!((path.arrival - (q - rx).normalize()).length() < 1e-12);
}

#[test]
fn second_order_between_parallel_walls_matches_double_image() {
    let other = r#"[[buildings]]
shape = "box"
name = "opposite"
material = "metal"
min = [-31.0, -50.0, 0.0]
max = [-30.0, 50.0, 30.0]"#;
    let sim = Simulator::new(&parse(&wall_scene(other, 2)).unwrap());
    let rx = Vec3::new(5.0, 8.0, 10.0);
    // Tx -> wall at x = 20 -> wall at x = -30 -> Rx: image in x = 20, then in x = -30.
    let first = Vec3::new(40.0, 0.0, 10.0);
    let second = Vec3::new(-60.0 - first.x, 0.0, 10.0);
    // Tx -> x = -30 -> x = 20 -> Rx.
    let first_b = Vec3::new(-60.0, 0.0, 10.0);
    let second_b = Vec3::new(40.0 - first_b.x, 0.0, 10.0);
    let mut expected = [(second - rx).length() / C, (second_b - rx).length() / C];
    expected.sort_by(f64::total_cmp);
    let mut found: Vec<f64> =
        sim.static_paths(0).iter().filter(|p| p.kind == PathKind::Reflection { order: 2 }).map(|p| p.delay_s).collect();
    found.sort_by(f64::total_cmp);
    assert_eq!(found.len(), 2, "{found:?}");
    for (f, e) in found.iter().zip(expected) {
        assert!(rel(*f, e) < 1e-12);
    }
}

#[test]
fn a_blocked_leg_removes_the_path() {
    // The reflection point is (20, 4.571, 10); one blocker on each leg, neither on the LoS.
    let on_leg_to_rx = r#"[[buildings]]
shape = "box"
name = "blocker"
material = "wood"
min = [11.0, 5.5, 0.0]
max = [14.0, 7.0, 20.0]"#;
    let on_leg_from_tx = r#"[[buildings]]
shape = "box"
name = "blocker"
material = "wood"
min = [9.0, 1.5, 0.0]
max = [11.0, 3.0, 20.0]"#;
    for blocker in [on_leg_to_rx, on_leg_from_tx] {
        let sim = Simulator::new(&parse(&wall_scene(blocker, 1)).unwrap());
        let paths = sim.static_paths(0);
        assert!(order_one(paths).iter().all(|p| p.interactions[0].point.x != 20.0), "{paths:?}");
        assert!(paths.iter().any(|p| p.kind == PathKind::LineOfSight));
    }
}

#[test]
fn static_paths_are_reciprocal() {
    let buildings = r#"[[buildings]]
shape = "box"
name = "a"
material = "brick"
min = [10.0, 15.0, 0.0]
max = [19.0, 30.0, 18.0]
[[buildings]]
shape = "extruded"
name = "b"
material = "glass"
footprint = [[-20.0, -30.0], [18.0, -25.0], [15.0, -12.0], [-15.0, -15.0]]
height_m = 25.0
[ground]
material = "wet_ground""#;
    let forward = wall_scene(buildings, 2);
    let backward = forward
        .replace("position = [0.0, 0.0, 10.0]", "position = [X]")
        .replace("position = [5.0, 8.0, 10.0]", "position = [0.0, 0.0, 10.0]")
        .replace("position = [X]", "position = [5.0, 8.0, 10.0]");
    let sorted = |text: &str| {
        let sim = Simulator::new(&parse(text).unwrap());
        let mut paths = sim.static_paths(0).to_vec();
        paths.sort_by(|a, b| a.delay_s.total_cmp(&b.delay_s));
        paths
    };
    let (f, b) = (sorted(&forward), sorted(&backward));
    assert!(f.len() >= 6, "want rich multipath, got {}", f.len());
    assert_eq!(f.len(), b.len());
    for (x, y) in f.iter().zip(&b) {
        assert!(rel(x.delay_s, y.delay_s) < 1e-13);
        assert!((x.gain - y.gain).norm() / x.gain.norm() < 1e-9, "{x:?}\n{y:?}");
        assert!((x.departure - y.arrival).length() < 1e-9);
    }
}
