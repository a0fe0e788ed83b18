//! Mesh files, in mm: STL (binary and ASCII) and Wavefront OBJ (`v` and `f` statements,
//! polygons fan-triangulated, `a/b/c` and negative indices accepted, other statements
//! ignored), read with small parsers of our own; and a binary STL writer for generated parts.
//!
//! A binary STL is an 80-byte header, a little-endian u32 triangle count and 50 bytes per
//! triangle (normal, three vertices as f32, a u16 attribute). A file whose size matches that
//! layout is read as binary, even if its header begins with `solid`.

use std::path::Path;

use nalgebra::Point3;

use super::mesh::{Mesh, MeshError};

/// Read an STL or OBJ file (chosen by extension).
pub fn load_mesh_file(file: &Path) -> Result<Mesh, MeshError> {
    let name = file.display().to_string();
    let bytes = std::fs::read(file).map_err(|e| MeshError::Read {
        source_name: name.clone(),
        message: e.to_string(),
    })?;
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("stl") => parse_stl(&bytes, &name),
        Some("obj") => {
            let text = std::str::from_utf8(&bytes).map_err(|e| MeshError::Syntax {
                source_name: name.clone(),
                line: 0,
                message: format!("not UTF-8 text: {e}"),
            })?;
            parse_obj(text, &name)
        }
        _ => Err(MeshError::UnknownFormat { source_name: name }),
    }
}

/// Parse STL bytes, binary or ASCII.
pub fn parse_stl(bytes: &[u8], source_name: &str) -> Result<Mesh, MeshError> {
    if bytes.len() >= 84 {
        let declared = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
        let expected = 84 + 50 * declared as u64;
        if expected == bytes.len() as u64 {
            return parse_stl_binary(bytes, declared, source_name);
        }
        let ascii = bytes.trim_ascii_start().starts_with(b"solid");
        if !ascii {
            return Err(MeshError::Truncated {
                source_name: source_name.to_string(),
                declared,
                expected_bytes: expected,
                actual_bytes: bytes.len() as u64,
            });
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| MeshError::Syntax {
        source_name: source_name.to_string(),
        line: 0,
        message:
            "neither a binary STL (size must be 84 + 50 * triangle count bytes) nor ASCII STL text"
                .to_string(),
    })?;
    parse_stl_ascii(text, source_name)
}

fn parse_stl_binary(bytes: &[u8], count: u32, source_name: &str) -> Result<Mesh, MeshError> {
    let mut corners = Vec::with_capacity(count as usize * 3);
    for t in 0..count as usize {
        let rec = &bytes[84 + 50 * t..84 + 50 * (t + 1)];
        for k in 0..3 {
            let at = 12 + 12 * k;
            let f = |o: usize| {
                f32::from_le_bytes([
                    rec[at + o],
                    rec[at + o + 1],
                    rec[at + o + 2],
                    rec[at + o + 3],
                ]) as f64
            };
            corners.push(Point3::new(f(0), f(4), f(8)));
        }
    }
    from_corners(&corners, source_name)
}

fn parse_stl_ascii(text: &str, source_name: &str) -> Result<Mesh, MeshError> {
    let syntax = |line: usize, message: String| MeshError::Syntax {
        source_name: source_name.to_string(),
        line,
        message,
    };
    let mut corners = Vec::new();
    let mut in_loop = 0usize;
    let mut saw_solid = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let mut words = raw.split_whitespace();
        let Some(key) = words.next() else { continue };
        match key {
            "solid" => saw_solid = true,
            "vertex" => {
                let coords: Vec<&str> = words.collect();
                if coords.len() != 3 {
                    return Err(syntax(
                        line,
                        format!("`vertex` needs 3 numbers, found {}", coords.len()),
                    ));
                }
                let mut p = [0.0; 3];
                for (k, w) in coords.iter().enumerate() {
                    p[k] = w
                        .parse()
                        .map_err(|_| syntax(line, format!("`{w}` is not a number")))?;
                }
                corners.push(Point3::new(p[0], p[1], p[2]));
                in_loop += 1;
            }
            "outer" => in_loop = 0,
            "endloop" => {
                if in_loop != 3 {
                    return Err(syntax(
                        line,
                        format!("a facet loop needs exactly 3 vertices, found {in_loop}"),
                    ));
                }
            }
            "facet" | "endfacet" | "endsolid" => {}
            other => return Err(syntax(line, format!("unexpected `{other}` in ASCII STL"))),
        }
    }
    if !saw_solid {
        return Err(syntax(1, "ASCII STL must begin with `solid`".to_string()));
    }
    if corners.len() % 3 != 0 {
        return Err(syntax(
            text.lines().count(),
            format!("{} vertices do not make whole triangles", corners.len()),
        ));
    }
    from_corners(&corners, source_name)
}

fn from_corners(corners: &[Point3<f64>], source_name: &str) -> Result<Mesh, MeshError> {
    let (vertices, index) = Mesh::weld(corners);
    let faces: Vec<[i64; 3]> = index.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Mesh::from_raw(source_name, vertices, &faces)
}

/// Parse OBJ text: `v x y z [w]` and `f i j k ...` (1-based, negative = relative).
pub fn parse_obj(text: &str, source_name: &str) -> Result<Mesh, MeshError> {
    let syntax = |line: usize, message: String| MeshError::Syntax {
        source_name: source_name.to_string(),
        line,
        message,
    };
    let mut vertices = Vec::new();
    let mut faces: Vec<[i64; 3]> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        match words.next() {
            Some("v") => {
                let coords: Vec<&str> = words.collect();
                if coords.len() < 3 || coords.len() > 4 {
                    return Err(syntax(
                        line,
                        format!(
                            "`v` needs 3 coordinates (and an optional w), found {}",
                            coords.len()
                        ),
                    ));
                }
                let mut p = [0.0; 3];
                for k in 0..3 {
                    p[k] = coords[k]
                        .parse()
                        .map_err(|_| syntax(line, format!("`{}` is not a number", coords[k])))?;
                }
                vertices.push(Point3::new(p[0], p[1], p[2]));
            }
            Some("f") => {
                let mut poly = Vec::new();
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let idx: i64 = first
                        .parse()
                        .map_err(|_| syntax(line, format!("`{w}` is not a vertex index")))?;
                    let zero_based = match idx {
                        0 => {
                            return Err(syntax(
                                line,
                                "vertex index 0: OBJ indices start at 1 (or are negative)"
                                    .to_string(),
                            ));
                        }
                        k if k > 0 => k - 1,
                        k => vertices.len() as i64 + k,
                    };
                    poly.push(zero_based);
                }
                if poly.len() < 3 {
                    return Err(syntax(
                        line,
                        format!("a face needs at least 3 vertices, found {}", poly.len()),
                    ));
                }
                for k in 1..poly.len() - 1 {
                    faces.push([poly[0], poly[k], poly[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Mesh::from_raw(source_name, vertices, &faces)
}

/// Binary STL bytes of a mesh (f32 coordinates, facet normals from the winding).
pub fn stl_binary_bytes(mesh: &Mesh, header: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(84 + 50 * mesh.triangles.len());
    let mut head = [0u8; 80];
    for (d, s) in head.iter_mut().zip(header.bytes()) {
        *d = s;
    }
    out.extend_from_slice(&head);
    out.extend_from_slice(&(mesh.triangles.len() as u32).to_le_bytes());
    for tri in &mesh.triangles {
        let p = tri.map(|i| mesh.vertices[i as usize]);
        let n = (p[1] - p[0])
            .cross(&(p[2] - p[0]))
            .try_normalize(0.0)
            .unwrap_or_default();
        for c in [n.x, n.y, n.z] {
            out.extend_from_slice(&(c as f32).to_le_bytes());
        }
        for v in p {
            for c in [v.x, v.y, v.z] {
                out.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}
