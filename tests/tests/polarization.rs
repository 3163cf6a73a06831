//! Polarization along every specular path (issue 16), against an independent route: numpy
//! recomputes each path's complex gain from its vertices in `paths --json` form, tracking the
//! antenna's field as a Jones vector through every bounce (TE/TM split in the local bases of
//! each plane of incidence, the textbook Fresnel coefficients of the half-space, ITU-R P.2040's
//! single-layer slab for the walls) and projecting it onto the receiving antenna's polarization;
//! at the UAV, the co-polar and (with depolarization) cross-polar parts of both legs.
//! Scene: a ground and one box building (a 0.2 m slab) of known permittivity and conductivity,
//! isotropic antennas, both polarizations, a UAV between the
//! building and the receivers, so that the paths include ground, facade, roof and two-bounce
//! reflections and the UAV's echoes with one and two bounces.

use skysense_sim::{Scene, Simulator, SionnaPaths, TargetState, Vec3};

use crate::util::{run_python, tempdir};

fn scene(polarization: &str, depolarization: f64) -> String {
    format!(
        r#"name = "jones-check"
[radio]
carrier_hz = 3.75e9
subcarrier_spacing_hz = 62.5e3
num_subcarriers = 64
snapshot_interval_s = 320e-6
polarization = "{polarization}"
reflection_order = 2

[materials.soil]
relative_permittivity = 15.0
conductivity_s_per_m = 0.02

[materials.wall]
relative_permittivity = 5.0
conductivity_s_per_m = 0.05
thickness_m = 0.2

[ground]
material = "soil"

[[buildings]]
shape = "box"
name = "block"
material = "wall"
min = [30.0, -40.0, 0.0]
max = [50.0, 30.0, 20.0]

[transmitter]
name = "Tx"
position = [0.0, 0.0, 15.0]
power_dbm = 30.0

[[receivers]]
name = "RX0"
position = [10.0, 35.0, 4.0]

[[receivers]]
name = "RX1"
position = [-15.0, -20.0, 9.0]

[target]
rcs_m2 = 0.1
bounces = true
depolarization = {depolarization}

[noise]
model = "snr"
snr_db = 20.0

[flight]
min = [-60.0, -60.0, 5.0]
max = [60.0, 60.0, 40.0]
"#
    )
}

/// Recomputes every path's complex gain from its vertices (up to one constant for the static
/// paths and one for the target paths, taken from the line of sight and the direct echo);
/// `argv`: paths JSON, polarization, the UAV's depolarization x. The UAV scatters with the
/// matrix [[sqrt(1 - x), sqrt(x)], [sqrt(x), 0]] over (antenna polarization, orthogonal) at
/// its legs. Prints the number of checked paths per kind, then "ok".
const CHECK: &str = r#"
import sys, json, numpy as np
out, antenna, x = json.load(open(sys.argv[1])), sys.argv[2], float(sys.argv[3])
other = "horizontal" if antenna == "vertical" else "vertical"
f_c, eps0 = 3.75e9, 8.8541878128e-12
lam = 299792458.0 / f_c
eta = {"soil": 15.0 - 1j * 0.02 / (2 * np.pi * f_c * eps0), "wall": 5.0 - 1j * 0.05 / (2 * np.pi * f_c * eps0)}
box_min, box_max = np.array([30.0, -40.0, 0.0]), np.array([50.0, 30.0, 20.0])

def surface(v):
    """(unit normal, eta, slab thickness or None) of the surface the vertex v lies on."""
    if abs(v[2]) < 1e-6:
        return np.array([0.0, 0.0, 1.0]), eta["soil"], None
    for axis in range(3):
        for plane in (box_min[axis], box_max[axis]):
            if abs(v[axis] - plane) < 1e-6:
                n = np.zeros(3); n[axis] = 1.0
                return n, eta["wall"], 0.2
    raise AssertionError(f"vertex {v} on no surface")

def field_dir(k, pol):
    axis = np.array([1.0, 0, 0]) if np.linalg.norm(np.cross(k, [0, 0, 1.0])) < 1e-9 else np.array([0, 0, 1.0])
    v = axis - k * (axis @ k) if pol == "vertical" else np.cross(axis, k)
    return v / np.linalg.norm(v)

def fresnel(cos_t, e, d):
    """TE and TM coefficients of a half-space, or (ITU-R P.2040) of a slab of thickness d."""
    root = np.sqrt(e - (1 - cos_t ** 2))
    r = np.array([(cos_t - root) / (cos_t + root), (e * cos_t - root) / (e * cos_t + root)])
    if d is None:
        return r
    g = np.exp(-2j * (2 * np.pi * d / lam) * root)
    return r * (1 - g) / (1 - r ** 2 * g)

def leg(points, launched=None, received=None):
    """Factor of the specular chain through `points` (first and last are the ends) between a
    field launched and one received with the given polarizations (default: the antennas')."""
    launched, received = launched or antenna, received or antenna
    k = points[1] - points[0]; k = k / np.linalg.norm(k)
    field = field_dir(k, launched).astype(complex)
    for i in range(1, len(points) - 1):
        n, e, d = surface(points[i])
        k_out = points[i + 1] - points[i]; k_out = k_out / np.linalg.norm(k_out)
        assert np.allclose(k_out, k - 2 * (k @ n) * n, atol=1e-9), "not specular"
        r_s, r_p = fresnel(abs(k @ n), e, d)
        c = np.cross(k, n)
        if np.linalg.norm(c) < 1e-12:
            field = r_s * field
        else:
            s = c / np.linalg.norm(c)
            field = r_s * (field @ s) * s + r_p * (field @ np.cross(s, k)) * np.cross(s, k_out)
        k = k_out
    return field @ field_dir(k, received)

tx = np.array(out["transmitter"]["position"])
uav = np.array(out["target"]["position"])
counts = {}
for r in out["receivers"]:
    rx = np.array(r["position"])
    a = np.array(r["a"])[:, 0] + 1j * np.array(r["a"])[:, 1]
    inter, vert, kinds = np.array(r["interactions"]), np.array(r["vertices"]), r["kind"]
    expected, reference = np.zeros(len(a), complex), {}
    for p, kind in enumerate(kinds):
        if kind == "diffuse":
            continue
        used = (inter[:, p] != "none") & (inter[:, p] != "los")
        chain = [tx] + list(vert[used, p]) + [rx]
        length = lambda c: sum(np.linalg.norm(np.diff(np.array(c), axis=0), axis=1))
        if "target" in kind:
            t = [i for i, x in enumerate(inter[used, p]) if x == "target"][0] + 1
            before, after = chain[: t + 1], chain[t:]
            t, t_cross = leg(before), leg(before, received=other)
            r, r_cross = leg(after), leg(after, launched=other)
            scattering = np.sqrt(1 - x) * t * r + np.sqrt(x) * (t * r_cross + t_cross * r)
            expected[p] = scattering / (length(before) * length(after))
        else:
            expected[p] = leg(chain) * lam / (4 * np.pi * length(chain))
        expected[p] *= np.exp(-2j * np.pi * length(chain) / lam)  # the carrier phase over the path
        group = "target" if "target" in kind else "static"
        if kind in ("los", "target"):
            reference[group] = a[p] / expected[p]
        counts[kind] = counts.get(kind, 0) + 1
    for p, kind in enumerate(kinds):
        if kind == "diffuse":
            continue
        want = reference["target" if "target" in kind else "static"] * expected[p]
        assert abs(a[p] - want) <= 1e-9 * abs(want) + 1e-15, (r["name"], p, kind, a[p], want)
print(sorted(counts.items()))
print("ok")
"#;

#[test]
fn every_specular_path_carries_the_jones_vector_of_its_antennas() {
    let dir = tempdir();
    let state = TargetState { position: Vec3::new(20.0, 5.0, 10.0), velocity: Vec3::new(1.0, -2.0, 0.0) };
    // Both polarizations, the co-polar UAV and one that depolarizes 30 % of its power.
    for (polarization, depolarization) in
        [("vertical", 0.0), ("horizontal", 0.0), ("vertical", 0.3), ("horizontal", 0.3)]
    {
        let path = dir.path().join(format!("{polarization}.toml"));
        std::fs::write(&path, scene(polarization, depolarization)).unwrap();
        let sim = Simulator::new(&Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}")));
        let json = dir.path().join(format!("{polarization}.json"));
        std::fs::write(&json, serde_json::to_string(&SionnaPaths::new(&sim, &state)).unwrap()).unwrap();
        let printed = run_python(CHECK, &[json.to_str().unwrap(), polarization, &depolarization.to_string()]);
        eprintln!("{polarization}: {printed}");
        assert!(printed.trim_end().ends_with("ok"), "{printed}");
        // The paths that matter were there to be checked: facade and two-bounce reflections and
        // the UAV's echoes with one and two bounces, on either leg and split over both.
        let kinds = ["'ground'", "'reflection-1'", "'reflection-2'", "'bounce+target'", "'target+bounce'"];
        let two = ["'bounce+bounce+target'", "'bounce+target+bounce'", "'target+bounce+bounce'"];
        for kind in kinds.into_iter().chain(two) {
            assert!(printed.contains(kind), "{polarization}: no {kind} path checked: {printed}");
        }
    }
}
