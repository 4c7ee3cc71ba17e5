//! The base mesh: a Wavefront OBJ with `v`, `vt`, `f v/vt` and `g` lines.
//!
//! Positions are MakeHuman's: decimetres, right-handed, +Y up, the body facing +Z, its left at +X.

use crate::error::{self, Result};
use nalgebra::Vector3;
use std::path::Path;

/// One polygon of the mesh (MakeHuman's base mesh has only quads; triangles are kept too).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    /// 0-based vertex indices; only the first [`Face::len`] are used.
    pub verts: [u32; 4],
    /// 0-based texture-coordinate indices, parallel to `verts`.
    pub uvs: [u32; 4],
    /// 3 or 4.
    pub len: u8,
    /// Index into [`Mesh::groups`] of the `g` group the face was in.
    pub group: u16,
}

impl Face {
    /// The corners' vertex indices.
    pub fn corners(&self) -> &[u32] {
        &self.verts[..self.len as usize]
    }
}

/// A polygon mesh as read from an OBJ file.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Vertex positions in file order (decimetres, MakeHuman axes).
    pub positions: Vec<Vector3<f64>>,
    /// Texture coordinates `(u, v)` in file order, OBJ convention (v up; image row = (1 − v) · height).
    pub uvs: Vec<[f64; 2]>,
    /// Faces in file order.
    pub faces: Vec<Face>,
    /// Distinct group names in order of first appearance; a group that recurs in several `g`
    /// runs has one entry. Faces before any `g` line are in group `default`.
    pub groups: Vec<String>,
}

impl Mesh {
    /// Reads an OBJ file.
    pub fn load(path: &Path) -> Result<Mesh> {
        Mesh::parse(&error::read_to_string(path)?, path)
    }

    /// Parses OBJ text; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Mesh> {
        let mut mesh = Mesh {
            positions: Vec::new(),
            uvs: Vec::new(),
            faces: Vec::new(),
            groups: Vec::new(),
        };
        let mut group: Option<u16> = None;
        for (i, line) in text.lines().enumerate() {
            let n = i + 1;
            let mut words = line.split_whitespace();
            let Some(key) = words.next() else { continue };
            match key {
                "v" => {
                    let c = floats::<3>(&mut words, path, n, "v")?;
                    mesh.positions.push(Vector3::new(c[0], c[1], c[2]));
                }
                "vt" => mesh.uvs.push(floats::<2>(&mut words, path, n, "vt")?),
                "g" => {
                    let name = words.collect::<Vec<_>>().join(" ");
                    group = Some(mesh.group_index(&name, path, n)?);
                }
                "f" => {
                    let g = match group {
                        Some(g) => g,
                        None => mesh.group_index("default", path, n)?,
                    };
                    group = Some(g);
                    let face = parse_face(words, path, n, g)?;
                    mesh.faces.push(face);
                }
                // Comments, smoothing, objects and materials carry nothing the body model needs.
                _ => {}
            }
        }
        // Indices are checked once all lines are read: OBJ allows faces before their vertices.
        for (fi, f) in mesh.faces.iter().enumerate() {
            for k in 0..f.len as usize {
                if f.verts[k] as usize >= mesh.positions.len() {
                    return Err(error::invalid(
                        path,
                        format!(
                            "face {fi}: vertex {} out of range ({} vertices)",
                            f.verts[k] + 1,
                            mesh.positions.len()
                        ),
                    ));
                }
                if f.uvs[k] != u32::MAX && f.uvs[k] as usize >= mesh.uvs.len() {
                    return Err(error::invalid(
                        path,
                        format!(
                            "face {fi}: texture coordinate {} out of range ({} vt)",
                            f.uvs[k] + 1,
                            mesh.uvs.len()
                        ),
                    ));
                }
            }
        }
        Ok(mesh)
    }

    fn group_index(&mut self, name: &str, path: &Path, line: usize) -> Result<u16> {
        if let Some(i) = self.groups.iter().position(|g| g == name) {
            return Ok(i as u16);
        }
        let i = u16::try_from(self.groups.len())
            .map_err(|_| error::parse(path, line, "more than 65535 groups"))?;
        self.groups.push(name.to_string());
        Ok(i)
    }

    /// The sorted distinct vertices of the faces in group `name` (empty if there is no such group).
    pub fn group_vertices(&self, name: &str) -> Vec<u32> {
        let Some(g) = self.groups.iter().position(|n| n == name) else {
            return Vec::new();
        };
        let mut v: Vec<u32> = self
            .faces
            .iter()
            .filter(|f| f.group as usize == g)
            .flat_map(|f| f.corners().iter().copied())
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// The faces of group `name`.
    pub fn group_faces(&self, name: &str) -> impl Iterator<Item = &Face> {
        let g = self.groups.iter().position(|n| n == name);
        self.faces
            .iter()
            .filter(move |f| Some(f.group as usize) == g)
    }

    /// Triangles `(a, b, c)` of the faces of group `name`, quads split along their 0–2 diagonal.
    pub fn group_triangles(&self, name: &str) -> Vec<[u32; 3]> {
        let mut t = Vec::new();
        for f in self.group_faces(name) {
            let v = f.verts;
            t.push([v[0], v[1], v[2]]);
            if f.len == 4 {
                t.push([v[0], v[2], v[3]]);
            }
        }
        t
    }
}

fn floats<const N: usize>(
    words: &mut std::str::SplitWhitespace<'_>,
    path: &Path,
    line: usize,
    key: &str,
) -> Result<[f64; N]> {
    let mut out = [0.0f64; N];
    for (k, o) in out.iter_mut().enumerate() {
        let w = words.next().ok_or_else(|| {
            error::parse(path, line, format!("`{key}` needs {N} numbers, got {k}"))
        })?;
        *o = w
            .parse()
            .map_err(|_| error::parse(path, line, format!("`{key}`: `{w}` is not a number")))?;
        if !o.is_finite() {
            return Err(error::parse(
                path,
                line,
                format!("`{key}`: `{w}` is not finite"),
            ));
        }
    }
    Ok(out)
}

/// One 1-based OBJ index (negative, relative indices are not used by MakeHuman and are refused).
fn index(s: &str, path: &Path, line: usize) -> Result<u32> {
    let i: u32 = s
        .parse()
        .map_err(|_| error::parse(path, line, format!("`f`: `{s}` is not a positive index")))?;
    if i == 0 {
        return Err(error::parse(path, line, "`f`: indices are 1-based, got 0"));
    }
    Ok(i - 1)
}

fn parse_face(
    words: std::str::SplitWhitespace<'_>,
    path: &Path,
    line: usize,
    group: u16,
) -> Result<Face> {
    let mut face = Face {
        verts: [0; 4],
        uvs: [u32::MAX; 4],
        len: 0,
        group,
    };
    for w in words {
        if face.len == 4 {
            return Err(error::parse(path, line, "`f`: more than 4 corners"));
        }
        let mut parts = w.split('/');
        let k = face.len as usize;
        face.verts[k] = index(parts.next().unwrap_or(""), path, line)?;
        if let Some(t) = parts.next().filter(|t| !t.is_empty()) {
            face.uvs[k] = index(t, path, line)?;
        }
        face.len += 1;
    }
    if face.len < 3 {
        return Err(error::parse(
            path,
            line,
            format!("`f`: {} corners, need 3 or 4", face.len),
        ));
    }
    Ok(face)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OBJ: &str = "# a unit quad and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\ng a\nf 1/1 2/2 3/3 4/4\ng b\nf 1/1 3/3 4/4\ng a\nf 2/2 3/3 4/4\n";

    #[test]
    fn parses_groups_faces_and_uvs() {
        let m = Mesh::parse(OBJ, Path::new("t.obj")).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.uvs[2], [1.0, 1.0]);
        assert_eq!(m.groups, vec!["a".to_string(), "b".to_string()]);
        assert_eq!(m.faces.len(), 3);
        assert_eq!(m.faces[0].corners(), &[0, 1, 2, 3]);
        assert_eq!(m.faces[0].uvs, [0, 1, 2, 3]);
        assert_eq!(m.faces[2].group, 0);
        assert_eq!(m.group_vertices("a"), vec![0, 1, 2, 3]);
        assert_eq!(m.group_vertices("b"), vec![0, 2, 3]);
        assert_eq!(
            m.group_triangles("a"),
            vec![[0, 1, 2], [0, 2, 3], [1, 2, 3]]
        );
    }

    #[test]
    fn errors_name_file_and_line() {
        let bad = "v 0 0 0\nv 1 x 0\n";
        let e = Mesh::parse(bad, Path::new("m.obj"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.obj:2:"), "{e}");
        let e = Mesh::parse("v 0 0 0\nf 1 2 0\n", Path::new("m.obj"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.obj:2:") && e.contains("1-based"), "{e}");
        let e = Mesh::parse("v 0 0 0\nf 1 2 3\n", Path::new("m.obj"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("out of range"), "{e}");
        let e = Mesh::parse("v 0 0\n", Path::new("m.obj"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.obj:1:") && e.contains("3 numbers"), "{e}");
    }
}
