//! Each kind of bad scene gives its own error, naming the file, field and line.

use std::path::PathBuf;

use skysense_sim::scene::{MeshError, Problem};
use skysense_sim::{Scene, SceneError};

use crate::util::{minimal, parse};

/// The line (1-based) of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

fn invalid(text: &str) -> (String, Option<usize>, Problem) {
    match parse(text) {
        Err(SceneError::Invalid { field, line, problem, .. }) => (field, line, problem),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn the_minimal_scene_is_valid() {
    parse(&minimal("")).unwrap();
}

#[test]
fn unknown_field_is_a_parse_error_at_its_line() {
    let text = minimal("").replace("rcs_m2 = 0.01", "rcs_m2 = 0.01\ncolour = \"red\"");
    match parse(&text) {
        Err(SceneError::Parse { line, message, .. }) => {
            assert!(message.contains("unknown field `colour`"), "{message}");
            assert_eq!(line, line_of(&text, "colour"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_value_is_a_parse_error() {
    let text = minimal("").replace("rcs_m2 = 0.01", "");
    match parse(&text) {
        Err(SceneError::Parse { message, file, .. }) => {
            assert!(message.contains("missing field `rcs_m2`"), "{message}");
            assert!(file.ends_with("inline.toml"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn nan_is_rejected_with_field_and_line() {
    let text = minimal("").replace("rcs_m2 = 0.01", "rcs_m2 = nan");
    let (field, line, problem) = invalid(&text);
    assert_eq!(field, "target.rcs_m2");
    assert_eq!(line, Some(line_of(&text, "rcs_m2")));
    assert!(matches!(problem, Problem::NotFinite { .. }));
    let error = parse(&text).unwrap_err().to_string();
    assert!(error.contains("inline.toml") && error.contains("target.rcs_m2"), "{error}");
}

#[test]
fn non_positive_sizes_are_rejected() {
    let flat = "[[buildings]]\nshape = \"box\"\nname = \"flat\"\nmaterial = \"brick\"\nmin = [60.0, 0.0, 0.0]\nmax = [70.0, 0.0, 10.0]";
    let (field, line, problem) = invalid(&minimal(flat));
    assert_eq!(field, "buildings[0].max");
    assert_eq!(line, Some(line_of(&minimal(flat), "max = [70.0")));
    assert_eq!(problem, Problem::NotPositive { value: 0.0 });
    let text = minimal("").replace("num_subcarriers = 64", "num_subcarriers = 0");
    assert_eq!(invalid(&text).0, "radio.num_subcarriers");
    let text = minimal("").replace("carrier_hz = 3.75e9", "carrier_hz = -1.0");
    assert_eq!(invalid(&text).2, Problem::NotPositive { value: -1.0 });
}

#[test]
fn receiver_inside_a_building_is_rejected() {
    let block = "[[buildings]]\nshape = \"extruded\"\nname = \"block\"\nmaterial = \"concrete\"\nfootprint = [[45.0, -5.0], [55.0, -5.0], [55.0, 5.0], [45.0, 5.0]]\nheight_m = 20.0";
    let (field, _, problem) = invalid(&minimal(block));
    assert_eq!(field, "receivers[0].position");
    assert!(
        matches!(problem, Problem::InsideSolid { ref station, ref solid, .. } if station == "RX0" && solid == "block")
    );
}

#[test]
fn transmitter_below_ground_is_rejected() {
    let text = minimal("").replace("position = [0.0, 0.0, 10.0]", "position = [0.0, 0.0, -1.0]");
    let (field, _, problem) = invalid(&text);
    assert_eq!(field, "transmitter.position");
    assert!(matches!(problem, Problem::InsideSolid { ref solid, .. } if solid == "ground"));
}

#[test]
fn flight_region_inside_solid_geometry_is_rejected() {
    let text = minimal("[[buildings]]\nshape = \"box\"\nname = \"hangar\"\nmaterial = \"metal\"\nmin = [190.0, 190.0, 0.0]\nmax = [230.0, 230.0, 30.0]")
        .replace("min = [-50.0, -50.0, 5.0]", "min = [200.0, 200.0, 5.0]")
        .replace("max = [50.0, 50.0, 40.0]", "max = [220.0, 220.0, 20.0]");
    let (field, _, problem) = invalid(&text);
    assert_eq!((field.as_str(), problem), ("flight", Problem::FlightRegionInsideSolid));
}

#[test]
fn unknown_material_and_thermal_noise_without_power_are_rejected() {
    let text = minimal("").replace("medium_dry_ground", "moon_dust");
    let (field, _, problem) = invalid(&text);
    assert_eq!(field, "ground.material");
    assert_eq!(problem, Problem::UnknownMaterial { name: "moon_dust".into() });
    let text = minimal("").replace("model = \"none\"", "model = \"thermal\"\nnoise_figure_db = 7.0");
    assert!(matches!(invalid(&text).2, Problem::Missing { .. }));
    let both = "[materials.odd]\nitu = \"glass\"\nrelative_permittivity = 3.0";
    assert_eq!(invalid(&minimal(both)).2, Problem::AmbiguousMaterial);
}

#[test]
fn self_intersecting_footprint_is_degenerate() {
    let bowtie = "[[buildings]]\nshape = \"extruded\"\nname = \"bowtie\"\nmaterial = \"brick\"\nfootprint = [[60.0, 0.0], [70.0, 10.0], [70.0, 0.0], [60.0, 10.0], [65.0, 20.0]]\nheight_m = 5.0";
    assert!(matches!(invalid(&minimal(bowtie)).2, Problem::Degenerate { .. }));
}

fn bad_dir_scene(file: &str) -> Result<Scene, SceneError> {
    let mesh = format!("[[buildings]]\nshape = \"mesh\"\nname = \"m\"\nmaterial = \"metal\"\nfile = \"{file}\"\noffset = [80.0, 0.0, 0.0]");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/bad");
    Scene::from_toml_str(&minimal(&mesh), dir.join("inline.toml"))
}

#[test]
fn missing_mesh_file_is_rejected() {
    match bad_dir_scene("nowhere.obj") {
        Err(SceneError::Mesh { building, problem: MeshError::Io { file, .. }, .. }) => {
            assert_eq!(building, "m");
            assert!(file.ends_with("nowhere.obj"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn malformed_meshes_name_file_and_line() {
    for (file, expected_line) in [("bad-vertex.obj", 2), ("bad-face.ply", 13)] {
        match bad_dir_scene(file) {
            Err(SceneError::Mesh { problem: MeshError::Malformed { file: f, line, message }, .. }) => {
                assert!(f.ends_with(file));
                assert_eq!(line, expected_line, "{message}");
            }
            other => panic!("{file}: {other:?}"),
        }
    }
}

#[test]
fn unknown_fields_in_tagged_tables_and_bad_tags_are_rejected() {
    let building = "[[buildings]]\nshape = \"box\"\nname = \"b\"\nmaterial = \"brick\"\nmin = [60.0, 0.0, 0.0]\nmax = [70.0, 5.0, 10.0]\nheight_m = 3.0";
    let text = minimal(building);
    match parse(&text) {
        Err(SceneError::Parse { line, message, .. }) => {
            assert!(message.contains("unknown field `height_m`"), "{message}");
            assert!(line >= line_of(&text, "[[buildings]]"), "{line}");
        }
        other => panic!("{other:?}"),
    }
    let text = minimal(&building.replace("\"box\"", "\"sphere\"").replace("\nheight_m = 3.0", ""));
    match parse(&text) {
        Err(SceneError::Parse { message, .. }) => assert!(message.contains("sphere"), "{message}"),
        other => panic!("{other:?}"),
    }
    let text = minimal("").replace("model = \"none\"", "model = \"none\"\nsnr_db = 3.0");
    assert!(matches!(parse(&text), Err(SceneError::Parse { .. })));
}

#[test]
fn a_slab_material_keeps_its_thickness_and_needs_a_positive_one() {
    let slab = "[materials.wall]\nitu = \"concrete\"\nthickness_m = 0.2";
    let scene = parse(&minimal(slab)).unwrap();
    assert!(scene.materials.iter().any(|(n, m)| n == "wall" && m.thickness_m == Some(0.2)), "{:?}", scene.materials);
    for bad in ["0.0", "-0.1"] {
        let (field, _, _) = invalid(&minimal(&slab.replace("0.2", bad)));
        assert_eq!(field, "materials.wall.thickness_m", "{bad}");
    }
}

#[test]
fn an_itu_material_outside_its_frequency_range_is_refused_naming_it() {
    // medium_dry_ground is defined for 1-10 GHz: 28 GHz is refused, 10 GHz is not.
    let text = minimal("").replace("carrier_hz = 3.75e9", "carrier_hz = 28e9");
    let (field, line, problem) = invalid(&text);
    assert_eq!((field.as_str(), line), ("radio.carrier_hz", Some(line_of(&text, "carrier_hz"))));
    match &problem {
        Problem::OutsideItuRange { material, itu, carrier_ghz } => {
            let got = (material.as_str(), itu.name(), itu.valid_ghz(), *carrier_ghz);
            assert_eq!(got, ("medium_dry_ground", "medium_dry_ground", (1.0, 10.0), 28.0));
        }
        other => panic!("{other:?}"),
    }
    let message = problem.to_string();
    assert!(message.contains("1-10 GHz") && message.contains("relative_permittivity"), "{message}");
    parse(&minimal("").replace("carrier_hz = 3.75e9", "carrier_hz = 10e9")).unwrap();
    // An unused material is not checked; explicit parameters are never refused.
    parse(&minimal("[materials.floor]\nitu = \"floorboard\"")).unwrap();
    let custom = "[materials.soil]\nrelative_permittivity = 15.0\nconductivity_s_per_m = 0.5";
    parse(
        &minimal(custom)
            .replace("carrier_hz = 3.75e9", "carrier_hz = 28e9")
            .replace("\"medium_dry_ground\"", "\"soil\""),
    )
    .unwrap();
}

#[test]
fn target_bounces_is_a_flag_or_a_count_within_the_image_method() {
    let with = |value: &str| minimal("").replace("rcs_m2 = 0.01", &format!("rcs_m2 = 0.01\nbounces = {value}"));
    let order = |text: &str| parse(text).unwrap().target.max_bounces;
    assert_eq!(order(&minimal("")), 2, "default: the reflection order");
    assert_eq!(order(&with("true").replace("snapshot_interval_s", "reflection_order = 1\nsnapshot_interval_s")), 1);
    assert_eq!((order(&with("false")), order(&with("3"))), (0, 3));
    let (field, _, problem) = invalid(&with("9"));
    assert_eq!(field, "target.bounces");
    assert!(matches!(problem, Problem::OutOfRange { .. }), "{problem:?}");
}
