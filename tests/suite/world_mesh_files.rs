//! Mesh files: STL (binary, ASCII) and OBJ read back known geometry, and every broken input
//! gets an error naming the file, the place and what is accepted.

use std::path::Path;

use geoloop::sim::world::mesh::Mesh;
use geoloop::sim::world::mesh_file::{load_mesh_file, parse_obj, parse_stl, stl_binary_bytes};
use nalgebra::{Point3, Vector3};

/// A unit cube as OBJ quads (outward, counter-clockwise).
const CUBE_OBJ: &str = "# cube\no cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
vn 0 0 1\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2/1/1 3/1/1 7/1/1 6/1/1\nf 3 4 8 7\nf -8 -4 -1 -5\n";

fn volume(m: &Mesh) -> f64 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.vertices[i as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

fn ascii_stl(m: &Mesh) -> String {
    let mut s = String::from("solid test\n");
    for t in &m.triangles {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for i in t {
            let v = m.vertices[*i as usize];
            s += &format!("      vertex {} {} {}\n", v.x, v.y, v.z);
        }
        s += "    endloop\n  endfacet\n";
    }
    s + "endsolid test\n"
}

#[test]
fn obj_cube_triangulated_and_outward() {
    let m = parse_obj(CUBE_OBJ, "cube.obj").unwrap();
    assert_eq!(m.vertices.len(), 8);
    assert_eq!(m.triangles.len(), 12);
    // Divergence theorem: a closed outward mesh of the unit cube encloses volume +1.
    assert!((volume(&m) - 1.0).abs() < 1e-12, "{}", volume(&m));
    // Corner normals point out along the diagonal.
    let n = m.normals[6];
    assert!(
        (n - Vector3::new(1.0, 1.0, 1.0).normalize()).norm() < 1e-12,
        "{n:?}"
    );
}

#[test]
fn stl_binary_and_ascii_round_trip() {
    let cube = parse_obj(CUBE_OBJ, "cube.obj").unwrap();
    let bin = stl_binary_bytes(&cube, "cube");
    assert_eq!(bin.len(), 84 + 50 * 12);
    let a = parse_stl(&bin, "cube.stl").unwrap();
    assert_eq!((a.vertices.len(), a.triangles.len()), (8, 12), "welded");
    assert!((volume(&a) - 1.0).abs() < 1e-12);
    let b = parse_stl(ascii_stl(&cube).as_bytes(), "cube.stl").unwrap();
    assert_eq!((b.vertices.len(), b.triangles.len()), (8, 12));
    assert!((volume(&b) - 1.0).abs() < 1e-12);
    // A binary header beginning with "solid" is still binary when the size matches.
    let mut tricky = bin.clone();
    tricky[..5].copy_from_slice(b"solid");
    assert_eq!(parse_stl(&tricky, "cube.stl").unwrap().triangles.len(), 12);
}

#[test]
fn load_by_extension_from_disk() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("c.OBJ");
    std::fs::write(&obj, CUBE_OBJ).unwrap();
    assert_eq!(load_mesh_file(&obj).unwrap().triangles.len(), 12);
    let ply = dir.path().join("c.ply");
    std::fs::write(&ply, "ply").unwrap();
    let e = load_mesh_file(&ply).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: unknown mesh format: accepted are .stl (binary or ASCII) and .obj",
            ply.display()
        )
    );
    let e = load_mesh_file(Path::new("/nonexistent/part.stl"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("/nonexistent/part.stl: cannot read the mesh file:"),
        "{e}"
    );
}

#[test]
fn error_empty() {
    let e = parse_obj("v 0 0 0\nv 1 0 0\n", "e.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "e.obj: the mesh has no triangles: at least one is needed"
    );
    let e = parse_stl(b"solid x\nendsolid x\n", "e.stl")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "e.stl: the mesh has no triangles: at least one is needed"
    );
    let mut empty_bin = vec![0u8; 84];
    empty_bin[80..84].copy_from_slice(&0u32.to_le_bytes());
    let e = parse_stl(&empty_bin, "e.stl").unwrap_err().to_string();
    assert_eq!(
        e,
        "e.stl: the mesh has no triangles: at least one is needed"
    );
}

#[test]
fn error_non_finite() {
    let e = parse_obj("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "n.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "n.obj: vertex 1 = (1, 0, NaN): coordinates must be finite"
    );
    let e = parse_stl(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 inf 0\nendloop\nendfacet\nendsolid\n", "n.stl")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "n.stl: vertex 2 = (0, inf, 0): coordinates must be finite"
    );
}

#[test]
fn error_bad_index() {
    let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n", "i.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "i.obj: triangle 1 uses vertex index 6: the mesh has 3 vertices (indices 0..3)"
    );
    let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", "i.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "i.obj: triangle 0 uses vertex index -1: the mesh has 3 vertices (indices 0..3)"
    );
    let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "i.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "i.obj: line 4: vertex index 0: OBJ indices start at 1 (or are negative)"
    );
    let e = Mesh::from_raw("raw", vec![Point3::origin(); 2], &[[0, 1, 2]])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "raw: triangle 0 uses vertex index 2: the mesh has 2 vertices (indices 0..2)"
    );
}

#[test]
fn error_degenerate() {
    // Collinear points.
    let e = parse_obj(
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 4\nf 1 2 3\n",
        "d.obj",
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("d.obj: triangle 1 is degenerate (area 0e0 mm^2): every triangle must have an area above"), "{e}");
    // A repeated vertex.
    let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 3\n", "d.obj")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("d.obj: triangle 0 is degenerate"), "{e}");
}

#[test]
fn error_syntax_and_truncation() {
    let e = parse_obj("v 0 0\n", "s.obj").unwrap_err().to_string();
    assert_eq!(
        e,
        "s.obj: line 1: `v` needs 3 coordinates (and an optional w), found 2"
    );
    let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "s.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "s.obj: line 4: a face needs at least 3 vertices, found 2"
    );
    let e = parse_obj("v 0 0 x\n", "s.obj").unwrap_err().to_string();
    assert_eq!(e, "s.obj: line 1: `x` is not a number");
    let e = parse_stl(
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n",
        "s.stl",
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        e,
        "s.stl: line 6: a facet loop needs exactly 3 vertices, found 2"
    );
    let e = parse_stl(
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1\n",
        "s.stl",
    )
    .unwrap_err()
    .to_string();
    assert_eq!(e, "s.stl: line 6: `vertex` needs 3 numbers, found 2");
    let e = parse_stl(b"solid x\nfacet normal 0 0 1\nbanana\n", "s.stl")
        .unwrap_err()
        .to_string();
    assert_eq!(e, "s.stl: line 3: unexpected `banana` in ASCII STL");
    let cube = parse_obj(CUBE_OBJ, "cube.obj").unwrap();
    let bin = stl_binary_bytes(&cube, "cube");
    let e = parse_stl(&bin[..bin.len() - 7], "t.stl")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "t.stl: binary STL declares 12 triangles (684 bytes) but has 677 bytes"
    );
    let e = parse_stl(&[0xff, 0xfe, 0x00], "t.stl")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "t.stl: line 0: neither a binary STL (size must be 84 + 50 * triangle count bytes) nor ASCII STL text"
    );
}
