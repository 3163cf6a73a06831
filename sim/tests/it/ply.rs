//! PLY in ASCII, binary little-endian and binary big-endian: one mesh (a square pyramid whose
//! base is a quad) written three ways, with extra properties and elements to skip, gives the
//! same vertices and triangles; malformed files name the file and the line or byte.

use skysense_sim::scene::mesh_file::read_mesh;
use skysense_sim::scene::MeshError;
use skysense_sim::Vec3;

use crate::util::TempDir;

/// Apex 4 over a 2 x 3 base; values exact in f32.
const VERTICES: [[f64; 3]; 5] = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 3.0, 0.0], [0.0, 3.0, 0.0], [1.0, 1.5, 4.0]];
/// The base quad, then four side triangles, wound outward.
const FACES: [&[u32]; 5] = [&[0, 3, 2, 1], &[0, 1, 4], &[1, 2, 4], &[2, 3, 4], &[3, 0, 4]];
/// What fan triangulation of FACES gives, written out by hand.
const TRIANGLES: [[u32; 3]; 6] = [[0, 3, 2], [0, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]];

/// The header shared by the three files, up to the face index list's types; the vertex element
/// carries a normal and a colour, and an `edge` element sits between vertices and faces.
fn header(format: &str, coordinate: &str, index: &str, list_name: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment written by the test\nelement vertex 5\n\
         property {coordinate} x\nproperty {coordinate} y\nproperty {coordinate} z\n\
         property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\n\
         element edge 1\nproperty int vertex1\nproperty int vertex2\n\
         element face 5\nproperty list uchar {index} {list_name}\nend_header\n"
    )
}

fn ascii() -> Vec<u8> {
    let mut s = header("ascii", "float", "int", "vertex_indices");
    for v in VERTICES {
        s.push_str(&format!("{} {} {} 0 0 1 255\n", v[0], v[1], v[2]));
    }
    s.push_str("0 4\n");
    for f in FACES {
        let list: Vec<String> = f.iter().map(u32::to_string).collect();
        s.push_str(&format!("{} {}\n", f.len(), list.join(" ")));
    }
    s.into_bytes()
}

/// Little-endian with f32 coordinates and u32 indices; big-endian with f64 and i32.
fn binary(big_endian: bool) -> Vec<u8> {
    let (format, coordinate, index, list_name) = if big_endian {
        ("binary_big_endian", "double", "int", "vertex_index")
    } else {
        ("binary_little_endian", "float", "uint", "vertex_indices")
    };
    let mut out = header(format, coordinate, index, list_name).into_bytes();
    let mut put = |bytes: &[u8]| out.extend_from_slice(bytes);
    for v in VERTICES {
        for x in v {
            if big_endian {
                put(&x.to_be_bytes());
            } else {
                put(&(x as f32).to_le_bytes());
            }
        }
        for n in [0.0f32, 0.0, 1.0] {
            put(&if big_endian { n.to_be_bytes() } else { n.to_le_bytes() });
        }
        put(&[255]);
    }
    for i in [0i32, 4] {
        put(&if big_endian { i.to_be_bytes() } else { i.to_le_bytes() });
    }
    for f in FACES {
        put(&[f.len() as u8]);
        for &i in f {
            put(&if big_endian { (i as i32).to_be_bytes() } else { i.to_le_bytes() });
        }
    }
    out
}

#[test]
fn ascii_little_and_big_endian_give_the_same_triangles() {
    let dir = TempDir::new("ply-forms");
    let expected: Vec<Vec3> = VERTICES.iter().map(|v| Vec3::from_array(*v)).collect();
    for (name, bytes) in [("ascii.ply", ascii()), ("le.ply", binary(false)), ("be.ply", binary(true))] {
        let path = dir.write(name, &bytes);
        let mesh = read_mesh(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(mesh.vertices, expected, "{name}");
        assert_eq!(mesh.triangles, TRIANGLES, "{name}");
    }
}

#[test]
fn truncated_binary_names_the_byte() {
    let dir = TempDir::new("ply-truncated");
    let bytes = binary(false);
    let path = dir.write("cut.ply", &bytes[..bytes.len() - 3]);
    match read_mesh(&path) {
        Err(MeshError::MalformedBinary { file, offset, message }) => {
            assert!(file.ends_with("cut.ply"));
            // The last index of the last face starts 4 bytes before the end of the full file.
            assert_eq!(offset, bytes.len() - 4, "{message}");
            assert!(message.contains("face 4"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn binary_index_out_of_range_names_the_face_byte() {
    let dir = TempDir::new("ply-index");
    let mut bytes = binary(false);
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&9u32.to_le_bytes());
    let path = dir.write("index.ply", &bytes);
    match read_mesh(&path) {
        Err(MeshError::MalformedBinary { offset, message, .. }) => {
            // The face record starts with its count byte, 1 + 3 * 4 bytes before the end.
            assert_eq!(offset, n - 13, "{message}");
            assert!(message.contains("vertex index 9 out of range"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn malformed_headers_and_ascii_lines_name_the_line() {
    let dir = TempDir::new("ply-header");
    let cases: [(&str, Vec<u8>, usize, &str); 4] = [
        (
            "format.ply",
            String::from_utf8(ascii()).unwrap().replace("format ascii", "format binary_middle_endian").into_bytes(),
            2,
            "unknown PLY format",
        ),
        (
            "type.ply",
            String::from_utf8(ascii()).unwrap().replace("property uchar red", "property colour red").into_bytes(),
            11,
            "unknown property type",
        ),
        (
            "extra.ply",
            String::from_utf8(ascii()).unwrap().replace("3 0 1 4", "3 0 1 4 7").into_bytes(),
            25,
            "more values",
        ),
        (
            "noz.ply",
            String::from_utf8(ascii()).unwrap().replace("property float z\n", "").into_bytes(),
            4,
            "lacks property `z`",
        ),
    ];
    for (name, bytes, line, needle) in cases {
        let path = dir.write(name, &bytes);
        match read_mesh(&path) {
            Err(MeshError::Malformed { file, line: l, message }) => {
                assert!(file.ends_with(name));
                assert_eq!(l, line, "{name}: {message}");
                assert!(message.contains(needle), "{name}: {message}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}
