//! Sionna RT / Mitsuba 3 scenes: an XML + PLY scene written here (a ground plane and one box)
//! gives the same paths as its TOML twin; the shipped example loads with the documented
//! materials and transforms; each bad input gives its own error naming file, element and line.

use skysense_sim::material::ItuMaterial;
use skysense_sim::scene::{MeshError, XmlProblem};
use skysense_sim::{Material, Path, Scene, SceneError, Simulator, TargetState, Vec3};

use crate::util::{rel, scenes_dir, TempDir};

/// Radio, stations, target, noise and flight shared by the twins; `head` adds top-level keys
/// and tables (before `[radio]`).
fn devices(head: &str) -> String {
    format!(
        r#"name = "twin"
{head}
[radio]
carrier_hz = 3.75e9
subcarrier_spacing_hz = 62.5e3
num_subcarriers = 64
snapshot_interval_s = 320e-6
reflection_order = 2
[transmitter]
name = "Tx"
position = [0.0, 0.0, 10.0]
[[receivers]]
name = "RX0"
position = [5.0, -15.0, 5.0]
[[receivers]]
name = "RX1"
position = [8.0, 8.0, 6.0]
[target]
rcs_m2 = 0.1
[noise]
model = "none"
[flight]
min = [-50.0, -50.0, 5.0]
max = [50.0, 50.0, 40.0]
"#
    )
}

/// The ground quad [-1, 1]^2 at z = 0 in binary big-endian PLY (double coordinates).
fn ground_ply() -> Vec<u8> {
    let mut out = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for [x, y] in [[-1.0f64, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]] {
        for v in [x, y, 0.0] {
            out.extend_from_slice(&v.to_be_bytes());
        }
    }
    out.push(4);
    for i in 0..4i32 {
        out.extend_from_slice(&i.to_be_bytes());
    }
    out
}

/// The unit cube [0, 1]^3 as six outward quads, ASCII PLY.
const CUBE_PLY: &str = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 3 7 6 2\n4 0 4 7 3\n4 1 2 6 5\n";

/// A scene XML with the ground scaled to 200 m and the cube to the box [20, 30] x [-10, 10] x
/// [0, 15]; `extra` goes inside `<scene>`.
fn twin_xml(extra: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="utf-8"?>
<scene version="2.1.0">
    <integrator type="path"><integer name="max_depth" value="12"/></integrator>
    <bsdf type="twosided" id="mat-itu_medium_dry_ground">
        <bsdf type="diffuse"><rgb value="0.5 0.5 0.5" name="reflectance"/></bsdf>
    </bsdf>
    <shape type="ply" id="mesh-ground">
        <string name="filename" value="meshes/ground.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world"><matrix value="200 0 0 0, 0 200 0 0, 0 0 1 0, 0 0 0 1"/></transform>
        <ref id="mat-itu_medium_dry_ground" name="bsdf"/>
    </shape>
    <shape type="ply" id="mesh-box">
        <string name="filename" value="meshes/cube.ply"/>
        <transform name="to_world">
            <scale x="10" y="20" z="15"/>
            <translate x="20" y="-10"/>
        </transform>
        <bsdf type="itu-radio-material"><string name="type" value="concrete"/></bsdf>
    </shape>
{extra}
</scene>
"#
    )
}

/// Writes the XML twin (meshes, XML with `extra`, TOML with `toml_head`) and loads it.
fn load_xml(dir: &TempDir, extra: &str, toml_head: &str) -> Result<Scene, SceneError> {
    dir.write("meshes/ground.ply", ground_ply());
    dir.write("meshes/cube.ply", CUBE_PLY);
    dir.write("scene.xml", twin_xml(extra));
    let toml = dir.write("scene.toml", devices(&format!("scene = \"scene.xml\"\n{toml_head}")));
    Scene::from_file(toml)
}

/// (delay, gain, Doppler) of every path, sorted by delay.
fn signature(paths: &[Path]) -> Vec<(f64, num_complex::Complex64, f64)> {
    let mut v: Vec<_> = paths.iter().map(|p| (p.delay_s, p.gain, p.doppler_hz)).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

#[test]
fn xml_and_ply_scene_gives_the_paths_of_its_toml_twin() {
    let dir = TempDir::new("mitsuba-twin");
    let xml = load_xml(&dir, "", "").unwrap_or_else(|e| panic!("{e}"));
    let toml = Scene::from_toml_str(
        &devices("[ground]\nmaterial = \"medium_dry_ground\"\nhalf_extent_m = 200.0\n[[buildings]]\nshape = \"box\"\nname = \"box\"\nmaterial = \"concrete\"\nmin = [20.0, -10.0, 0.0]\nmax = [30.0, 10.0, 15.0]"),
        dir.path().join("twin.toml"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(xml.buildings.iter().map(|b| b.name.as_str()).collect::<Vec<_>>(), ["ground", "box"]);
    let (a, b) = (Simulator::new(&xml), Simulator::new(&toml));
    let states = [
        TargetState { position: Vec3::new(10.0, 20.0, 25.0), velocity: Vec3::new(4.0, -2.0, 1.0) },
        TargetState { position: Vec3::new(40.0, -5.0, 12.0), velocity: Vec3::new(-3.0, 0.0, 0.0) },
    ];
    let mut kinds = std::collections::BTreeSet::new();
    for state in &states {
        for rx in 0..2 {
            kinds.extend(b.paths(rx, state).iter().map(|p| p.kind.to_string()));
            let (pa, pb) = (signature(&a.paths(rx, state)), signature(&b.paths(rx, state)));
            assert_eq!(pa.len(), pb.len(), "rx {rx}");
            for ((ta, ga, da), (tb, gb, db)) in pa.iter().zip(&pb) {
                assert!(rel(*ta, *tb) < 1e-9, "delay {ta} vs {tb}");
                assert!((ga - gb).norm() / gb.norm() < 1e-9, "gain {ga} vs {gb}");
                assert!((da - db).abs() <= 1e-9 * db.abs().max(1.0), "doppler {da} vs {db}");
            }
        }
    }
    let all = ["los", "ground", "reflection-1", "reflection-2", "target", "bounce+target", "target+bounce"];
    assert!(all.iter().all(|k| kinds.contains(*k)), "{kinds:?}");
}

#[test]
fn shipped_sionna_example_loads_with_its_materials_and_transforms() {
    let scene = Scene::from_file(scenes_dir().join("sionna-example/scene.toml")).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = scene.buildings.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["ground", "hall", "kiosk"]);
    let itu = |i: usize| scene.material(scene.buildings[i].material).clone();
    assert_eq!(itu(0), Material::Itu(ItuMaterial::MediumDryGround));
    assert_eq!(itu(1), Material::Itu(ItuMaterial::Concrete));
    assert_eq!(itu(2), Material::Itu(ItuMaterial::Glass));
    let bounds = |i: usize| {
        let pts: Vec<Vec3> = scene.buildings[i].solid.triangles().flatten().collect();
        let lo = pts.iter().fold(Vec3::splat(f64::MAX), |m, p| m.min(*p));
        let hi = pts.iter().fold(Vec3::splat(f64::MIN), |m, p| m.max(*p));
        (lo, hi)
    };
    assert_eq!(bounds(0), (Vec3::new(-300.0, -300.0, 0.0), Vec3::new(300.0, 300.0, 0.0)));
    assert_eq!(bounds(1), (Vec3::new(30.0, 20.0, 0.0), Vec3::new(50.0, 30.0, 12.0)));
    assert_eq!(bounds(2), (Vec3::new(-40.0, 30.0, 0.0), Vec3::new(-36.0, 34.0, 3.0)));
    let sim = Simulator::new(&scene);
    let state = TargetState { position: Vec3::new(0.0, 30.0, 20.0), velocity: Vec3::X };
    assert!(sim.paths(0, &state).len() > 3);
}

#[test]
fn rotate_turns_about_the_axis_right_handed_and_toml_materials_override() {
    let dir = TempDir::new("mitsuba-rotate");
    let shape = r#"<shape type="ply" id="turned"><string name="filename" value="meshes/cube.ply"/>
        <transform name="to_world"><rotate z="1" angle="90"/><translate value="-30, 0, 0"/></transform>
        <bsdf type="diffuse" id="mat-itu_glass"/></shape>"#;
    let head = "[materials.itu_glass]\nrelative_permittivity = 4.0\nconductivity_s_per_m = 0.0";
    let scene = load_xml(&dir, shape, head).unwrap_or_else(|e| panic!("{e}"));
    let turned = &scene.buildings[2];
    assert_eq!(turned.name, "turned");
    // The unit cube turned +90 deg about z maps x to y: it spans x in [-1, 0] before the shift.
    for p in turned.solid.triangles().flatten() {
        assert!((-31.0 - 1e-12..=-30.0 + 1e-12).contains(&p.x) && (-1e-12..=1.0 + 1e-12).contains(&p.y), "{p}");
    }
    assert_eq!(
        *scene.material(turned.material),
        Material::Custom { relative_permittivity: 4.0, conductivity_s_per_m: 0.0 }
    );
}

/// The 1-based line of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

/// Loads the twin with `extra` in the XML and returns the XML error's parts.
fn xml_error(name: &str, extra: &str) -> (usize, String, XmlProblem, String) {
    let dir = TempDir::new(name);
    match load_xml(&dir, extra, "") {
        Err(e @ SceneError::Xml { .. }) => {
            let text = e.to_string();
            let SceneError::Xml { file, line, element, problem } = e else { unreachable!() };
            assert!(file.ends_with("scene.xml"), "{file:?}");
            assert!(text.contains("scene.xml") && text.contains(&element), "{text}");
            (line, element, *problem, text)
        }
        other => panic!("{name}: expected an XML error, got {other:?}"),
    }
}

#[test]
fn each_bad_xml_input_gives_its_error_with_element_and_line() {
    let xml_line = |extra: &str, needle: &str| line_of(&twin_xml(extra), needle);

    let unknown = r#"<shape type="ply" id="odd"><string name="filename" value="meshes/cube.ply"/><ref id="mat-unobtainium"/></shape>
    <bsdf type="diffuse" id="mat-unobtainium"/>"#;
    let (line, element, problem, _) = xml_error("xml-material", unknown);
    assert_eq!(line, xml_line(unknown, "<bsdf type=\"diffuse\" id=\"mat-unobtainium\""));
    assert_eq!(element, "bsdf type=\"diffuse\" id=\"mat-unobtainium\"");
    assert!(matches!(problem, XmlProblem::UnknownMaterial { ref name } if name == "unobtainium"), "{problem:?}");

    let itu_type = r#"<shape type="ply" id="odd"><string name="filename" value="meshes/cube.ply"/><bsdf type="itu-radio-material"><string name="type" value="cheese"/></bsdf></shape>"#;
    let (_, _, problem, _) = xml_error("xml-itu-type", itu_type);
    assert!(matches!(problem, XmlProblem::UnknownMaterial { ref name } if name == "cheese"), "{problem:?}");

    let missing = r#"<shape type="ply" id="mesh-gone"><string name="filename" value="meshes/nowhere.ply"/><ref id="mat-itu_medium_dry_ground"/></shape>"#;
    let (line, element, problem, _) = xml_error("xml-missing-mesh", missing);
    assert_eq!((line, element.as_str()), (xml_line(missing, "mesh-gone"), "shape type=\"ply\" id=\"mesh-gone\""));
    assert!(
        matches!(problem, XmlProblem::Mesh(MeshError::Io { ref file, .. }) if file.ends_with("meshes/nowhere.ply")),
        "{problem:?}"
    );

    let cases: [(&str, &str, &str); 6] = [
        (
            "xml-sphere",
            r#"<shape type="sphere" id="ball"><float name="radius" value="1"/></shape>"#,
            "shape type `sphere`",
        ),
        (
            "xml-lookat",
            r#"<shape type="ply" id="x"><string name="filename" value="meshes/cube.ply"/><transform name="to_world"><lookat origin="0,0,0" target="1,0,0"/></transform><ref id="mat-itu_medium_dry_ground"/></shape>"#,
            "<lookat> in a transform",
        ),
        ("xml-include", r#"<include filename="more.xml"/>"#, "element <include>"),
        (
            "xml-group",
            r#"<shape type="ply" id="x"><string name="filename" value="meshes/cube.ply"/><shape type="ply"/></shape>"#,
            "element <shape> inside a shape",
        ),
        (
            "xml-projective",
            r#"<shape type="ply" id="x"><string name="filename" value="meshes/cube.ply"/><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1"/></transform><ref id="mat-itu_medium_dry_ground"/></shape>"#,
            "projective matrix",
        ),
        (
            "xml-pattern",
            r#"<shape type="ply" id="x"><string name="filename" value="meshes/cube.ply"/><transform name="to_world"><scale value="1 2"/></transform><ref id="mat-itu_medium_dry_ground"/></shape>"#,
            "expected 1 or 3 finite numbers",
        ),
    ];
    for (name, extra, needle) in cases {
        let (line, _, problem, text) = xml_error(name, extra);
        assert_eq!(line, xml_line(extra, extra.lines().next().unwrap()), "{name}");
        assert!(text.contains(needle), "{name}: {text}");
        assert!(matches!(problem, XmlProblem::Unsupported { .. } | XmlProblem::BadValue { .. }), "{name}: {problem:?}");
    }

    let dangling =
        r#"<shape type="ply" id="x"><string name="filename" value="meshes/cube.ply"/><ref id="mat-nothing"/></shape>"#;
    assert!(matches!(xml_error("xml-ref", dangling).2, XmlProblem::UnknownReference { ref id } if id == "mat-nothing"));
    let no_file = r#"<shape type="obj" id="x"><ref id="mat-itu_medium_dry_ground"/></shape>"#;
    assert!(matches!(xml_error("xml-filename", no_file).2, XmlProblem::Missing { .. }));
    let twice = r#"<shape type="ply" id="mesh-box"><string name="filename" value="meshes/cube.ply"/><ref id="mat-itu_medium_dry_ground"/></shape>"#;
    assert!(matches!(xml_error("xml-duplicate", twice).2, XmlProblem::Duplicate { ref id } if id == "box"));
    let broken = "<shape type=\"ply\" id=\"x\">\n<string name=\"filename\" value=\"meshes/cube.ply\"/>";
    let (line, _, problem, _) = xml_error("xml-syntax", broken);
    assert!(matches!(problem, XmlProblem::Syntax { .. }), "{problem:?}");
    assert!(line > xml_line(broken, "id=\"x\""), "{line}");
}

#[test]
fn an_xml_given_directly_or_missing_is_a_clear_error() {
    let dir = TempDir::new("xml-direct");
    load_xml(&dir, "", "").unwrap();
    match Scene::from_file(dir.path().join("scene.xml")) {
        Err(SceneError::Parse { message, .. }) => assert!(message.contains("scene = "), "{message}"),
        other => panic!("{other:?}"),
    }
    let toml = dir.write("other.toml", devices("scene = \"absent.xml\""));
    match Scene::from_file(toml) {
        Err(SceneError::Io { file, .. }) => assert!(file.ends_with("absent.xml")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_radio_materials_thickness_makes_it_a_slab() {
    let dir = TempDir::new("mitsuba-thickness");
    let shape = r#"<shape type="ply" id="slab"><string name="filename" value="meshes/cube.ply"/>
        <transform name="to_world"><translate value="-30, 0, 0"/></transform>
        <bsdf type="itu-radio-material" id="mat-itu_glass"><string name="type" value="glass"/>
        <float name="thickness" value="0.01"/></bsdf></shape>"#;
    let scene = load_xml(&dir, shape, "").unwrap_or_else(|e| panic!("{e}"));
    let slab = scene.buildings.iter().find(|b| b.name == "slab").expect("the slab building");
    let (concrete, glass) = (&scene.materials[scene.buildings[1].material].1, &scene.materials[slab.material].1);
    assert_eq!((concrete.thickness_m, glass.thickness_m), (None, Some(0.01)));
    let bad = shape.replace("0.01", "0");
    assert!(load_xml(&TempDir::new("mitsuba-thickness-bad"), &bad, "").is_err(), "a zero thickness is refused");
}
