//! PLY meshes on disk (docs/FORMATS.md: `meshes/<i>.ply`, "binary little-endian
//! or ASCII PLY, triangles"; the format of Turk, Stanford 1994).
//!
//! The writer emits binary little-endian PLY: `element vertex` with
//! `float x, y, z` (float32, session units) and `element face` with
//! `list uchar int vertex_indices`. The reader accepts binary little-endian
//! and ASCII PLY with any scalar types, skips properties and elements it
//! does not use, and fan-triangulates polygons.

use crate::geometry::{Mesh, Point3};
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a PLY file could not be read or written; every variant names the file.
#[derive(Debug, Error)]
pub enum PlyError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The header is not a PLY header vocap can read.
    #[error("{}: bad PLY header, line {line}: {message}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// 1-based header line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The body ends or breaks inside an element.
    #[error("{}: bad or truncated PLY data in element `{element}` item {item}: {message}", path.display())]
    Data {
        /// The file.
        path: PathBuf,
        /// The element being read.
        element: String,
        /// 0-based item within the element.
        item: usize,
        /// What is wrong.
        message: String,
    },
    /// A face names a vertex that does not exist.
    #[error("{}: face {face} uses vertex {index}, but the file has {vertices} vertices", path.display())]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// 0-based face.
        face: usize,
        /// The bad index.
        index: i64,
        /// Vertices in the file.
        vertices: usize,
    },
}

/// Write `mesh` to `path` as binary little-endian PLY.
pub fn write_ply(path: &Path, mesh: &Mesh) -> Result<(), PlyError> {
    let io = |source| PlyError::Io {
        path: path.to_owned(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    w.write_all(&encode_ply(mesh)).map_err(io)?;
    w.flush().map_err(io)
}

/// The binary little-endian PLY encoding of `mesh`.
pub fn encode_ply(mesh: &Mesh) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment vocap surface (session units)\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.triangles.len()
    );
    let mut out =
        Vec::with_capacity(header.len() + 12 * mesh.vertices.len() + 13 * mesh.triangles.len());
    out.extend_from_slice(header.as_bytes());
    for p in &mesh.vertices {
        for c in [p.x, p.y, p.z] {
            out.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for &v in t {
            out.extend_from_slice(&(v as i32).to_le_bytes());
        }
    }
    out
}

/// Read the triangle mesh of the PLY file at `path`.
pub fn read_ply(path: &Path) -> Result<Mesh, PlyError> {
    let bytes = std::fs::read(path).map_err(|source| PlyError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_ply(&bytes, path)
}

/// Scalar types of PLY properties.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// The fewest bytes one value takes: its size in binary, one
    /// character in ASCII.
    fn min_bytes(self, format: Format) -> usize {
        match format {
            Format::Ascii => 1,
            Format::BinaryLittleEndian => self.size(),
        }
    }

    fn decode(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")),
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

impl Element {
    /// The fewest bytes one item takes (lists empty).
    fn min_item_bytes(&self, format: Format) -> usize {
        self.properties
            .iter()
            .map(|p| match p {
                Property::Scalar(_, ty) | Property::List(_, ty, _) => ty.min_bytes(format),
            })
            .sum()
    }
}

/// The body's encoding.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    BinaryLittleEndian,
}

/// Reads the values of one item, in ASCII or binary.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    format: Format,
}

impl Body<'_> {
    fn value(&mut self, ty: Scalar) -> Result<f64, String> {
        match self.format {
            Format::BinaryLittleEndian => {
                let n = ty.size();
                let b = self
                    .bytes
                    .get(self.pos..self.pos + n)
                    .ok_or("the file ends early")?;
                self.pos += n;
                Ok(ty.decode(b))
            }
            Format::Ascii => {
                while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
                    self.pos += 1;
                }
                let start = self.pos;
                while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
                    self.pos += 1;
                }
                if start == self.pos {
                    return Err("the file ends early".into());
                }
                let word = std::str::from_utf8(&self.bytes[start..self.pos]).unwrap_or("?");
                word.parse::<f64>()
                    .map_err(|_| format!("`{word}` is not a number"))
            }
        }
    }
}

/// Parse the PLY file `bytes`; `path` names it in errors.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<Mesh, PlyError> {
    let header_err = |line: usize, message: String| PlyError::Header {
        path: path.to_owned(),
        line,
        message,
    };
    // The header: text lines up to `end_header`.
    let mut pos = 0;
    let mut lines = Vec::new();
    loop {
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(header_err(lines.len() + 1, "no `end_header` line".into()));
        };
        let line = String::from_utf8_lossy(&bytes[pos..pos + len])
            .trim()
            .to_string();
        pos += len + 1;
        let done = line == "end_header";
        lines.push(line);
        if done {
            break;
        }
    }
    if lines.first().map(String::as_str) != Some("ply") {
        return Err(header_err(1, "the file does not start with `ply`".into()));
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines.iter().enumerate().skip(1) {
        let line_no = n + 1;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] | ["end_header"] => {}
            ["format", "ascii", _] => format = Some(Format::Ascii),
            ["format", "binary_little_endian", _] => format = Some(Format::BinaryLittleEndian),
            ["format", other, ..] => {
                return Err(header_err(
                    line_no,
                    format!("unsupported format `{other}` (use ascii or binary_little_endian)"),
                ));
            }
            ["element", name, count] => {
                let count = count.parse().map_err(|_| {
                    header_err(line_no, format!("element count `{count}` is not a number"))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", rest @ ..] => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| header_err(line_no, "property before any element".into()))?;
                let ty = |name: &str| {
                    Scalar::parse(name).ok_or_else(|| {
                        header_err(line_no, format!("unknown property type `{name}`"))
                    })
                };
                let property = match rest {
                    ["list", count, item, name] => {
                        Property::List(name.to_string(), ty(count)?, ty(item)?)
                    }
                    [scalar, name] => Property::Scalar(name.to_string(), ty(scalar)?),
                    _ => {
                        return Err(header_err(
                            line_no,
                            format!("malformed property line `{line}`"),
                        ));
                    }
                };
                element.properties.push(property);
            }
            _ => return Err(header_err(line_no, format!("unexpected line `{line}`"))),
        }
    }
    let format = format.ok_or_else(|| header_err(2, "no `format` line".into()))?;
    let vertex_element = elements.iter().find(|e| e.name == "vertex");
    let Some(vertex_element) = vertex_element else {
        return Err(header_err(lines.len(), "no `vertex` element".into()));
    };
    for axis in ["x", "y", "z"] {
        if !vertex_element
            .properties
            .iter()
            .any(|p| matches!(p, Property::Scalar(n, _) if n == axis))
        {
            return Err(header_err(
                lines.len(),
                format!("the vertex element has no scalar `{axis}` property"),
            ));
        }
    }
    let vertex_count = vertex_element.count;
    // Counts are checked against the bytes present before anything is
    // allocated: a corrupt count is an error, not a huge allocation.
    let room = bytes.len() - pos;
    let mut needed = 0usize;
    for element in &elements {
        let at_least = element
            .count
            .checked_mul(element.min_item_bytes(format))
            .and_then(|n| n.checked_add(needed));
        match at_least {
            Some(n) if n <= room => needed = n,
            _ => {
                return Err(PlyError::Data {
                    path: path.to_owned(),
                    element: element.name.clone(),
                    item: 0,
                    message: format!(
                        "the header declares {} items, more than the {room} bytes of data hold",
                        element.count
                    ),
                });
            }
        }
    }

    let mut body = Body { bytes, pos, format };
    let mut mesh = Mesh::default();
    let mut face_no = 0usize;
    for element in &elements {
        let data_err = |item: usize, message: String| PlyError::Data {
            path: path.to_owned(),
            element: element.name.clone(),
            item,
            message,
        };
        let is_vertex = element.name == "vertex";
        let is_face = element.name == "face";
        if element.properties.is_empty() {
            // Items of no properties take no bytes: nothing to read.
            continue;
        }
        if is_vertex {
            mesh.vertices.reserve(element.count);
        }
        for item in 0..element.count {
            let mut xyz = [0.0; 3];
            for property in &element.properties {
                match property {
                    Property::Scalar(name, ty) => {
                        let v = body.value(*ty).map_err(|m| data_err(item, m))?;
                        if is_vertex {
                            match name.as_str() {
                                "x" => xyz[0] = v,
                                "y" => xyz[1] = v,
                                "z" => xyz[2] = v,
                                _ => {}
                            }
                        }
                    }
                    Property::List(name, count_ty, item_ty) => {
                        let n = body.value(*count_ty).map_err(|m| data_err(item, m))?;
                        if n < 0.0 || n.fract() != 0.0 {
                            return Err(data_err(item, format!("list length {n} is not a count")));
                        }
                        let left = bytes.len() - body.pos;
                        if n > (left / item_ty.min_bytes(format)) as f64 {
                            return Err(data_err(
                                item,
                                format!(
                                    "list length {n:?} is more than the {left} bytes left hold"
                                ),
                            ));
                        }
                        let mut indices = Vec::with_capacity(n as usize);
                        for _ in 0..n as usize {
                            indices.push(body.value(*item_ty).map_err(|m| data_err(item, m))?);
                        }
                        let is_polygon =
                            is_face && (name == "vertex_indices" || name == "vertex_index");
                        if !is_polygon {
                            continue;
                        }
                        if indices.len() < 3 {
                            return Err(data_err(
                                item,
                                format!("a face needs 3 or more vertices, not {}", indices.len()),
                            ));
                        }
                        let mut ids = Vec::with_capacity(indices.len());
                        for &v in &indices {
                            if v < 0.0 || v.fract() != 0.0 || v as usize >= vertex_count {
                                return Err(PlyError::IndexOutOfRange {
                                    path: path.to_owned(),
                                    face: face_no,
                                    index: v as i64,
                                    vertices: vertex_count,
                                });
                            }
                            ids.push(v as u32);
                        }
                        for i in 1..ids.len() - 1 {
                            mesh.triangles.push([ids[0], ids[i], ids[i + 1]]);
                        }
                    }
                }
            }
            if is_vertex {
                if let Some(axis) = (0..3).find(|&a| !xyz[a].is_finite()) {
                    return Err(data_err(
                        item,
                        format!(
                            "coordinate {} is non-finite ({})",
                            ["x", "y", "z"][axis],
                            xyz[axis]
                        ),
                    ));
                }
                mesh.vertices.push(Point3::new(xyz[0], xyz[1], xyz[2]));
            }
            if is_face {
                face_no += 1;
            }
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_pyramid() -> Mesh {
        Mesh::new(
            vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(1.0, 1.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(0.5, 0.5, 0.75),
            ],
            vec![
                [0, 3, 2],
                [0, 2, 1],
                [0, 1, 4],
                [1, 2, 4],
                [2, 3, 4],
                [3, 0, 4],
            ],
        )
    }

    #[test]
    fn a_mesh_round_trips_through_a_binary_file() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("000012.ply");
        let mut mesh = square_pyramid();
        mesh.vertices[4].z = 0.123_456_7;
        write_ply(&path, &mesh).expect("written");
        let back = read_ply(&path).expect("read back");
        assert_eq!(back.triangles, mesh.triangles);
        assert_eq!(back.vertices.len(), mesh.vertices.len());
        for (a, b) in back.vertices.iter().zip(&mesh.vertices) {
            assert!((a - b).norm() < 1e-7, "{a} vs {b}");
        }
        assert!(back.edge_report().is_closed_manifold());
    }

    #[test]
    fn an_ascii_file_with_a_quad_and_extra_properties_is_fan_triangulated() {
        let text = "ply\nformat ascii 1.0\ncomment made by hand\n\
            element vertex 5\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\n\
            element face 5\nproperty uchar flags\nproperty list uchar uint vertex_indices\n\
            end_header\n\
            0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n0.5 0.5 0.75 5\n\
            0 4 0 3 2 1\n0 3 0 1 4\n0 3 1 2 4\n0 3 2 3 4\n0 3 3 0 4\n";
        let mesh = parse_ply(text.as_bytes(), Path::new("hand.ply")).expect("valid");
        assert_eq!(mesh, square_pyramid());
    }

    #[test]
    fn malformed_files_are_errors_naming_the_file_and_the_problem() {
        let name = Path::new("meshes/000003.ply");
        let cases: [(&[u8], &str); 6] = [
            (b"plx\nformat ascii 1.0\nend_header\n", "does not start with `ply`"),
            (b"ply\nformat binary_big_endian 1.0\nend_header\n", "unsupported format"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header"),
            (
                b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0",
                "ends early",
            ),
            (
                b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                  element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 0 7\n",
                "uses vertex 7",
            ),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n", "no scalar `y`"),
        ];
        for (bytes, expected) in cases {
            let err = parse_ply(bytes, name).expect_err(expected);
            let text = err.to_string();
            assert!(text.starts_with("meshes/000003.ply: "), "{text}");
            assert!(text.contains(expected), "{text} should say {expected}");
        }
        let full = encode_ply(&square_pyramid());
        let truncated = &full[..full.len() - 5];
        let err = parse_ply(truncated, name).expect_err("truncated binary");
        assert!(
            matches!(err, PlyError::Data { ref element, .. } if element == "face"),
            "{err}"
        );
    }

    #[test]
    fn huge_counts_are_errors_before_any_allocation() {
        let name = Path::new("meshes/000004.ply");
        let head = "ply\nformat binary_little_endian 1.0\n\
            element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
        let mut body = Vec::new();
        for _ in 0..9 {
            body.extend_from_slice(&0f32.to_le_bytes());
        }
        let cases: [(String, Vec<u8>, &str); 4] = [
            // A face list of 2^31 indices in a file of a few bytes.
            (
                format!(
                    "{head}element face 1\nproperty list uint int vertex_indices\nend_header\n"
                ),
                [&body[..], &(1u32 << 31).to_le_bytes()[..], &[0; 12]].concat(),
                "list length 2147483648",
            ),
            // An element of 2^64-1 items of no properties.
            (
                format!("{head}element junk 18446744073709551615\nend_header\n"),
                body.clone(),
                "",
            ),
            // 2^62 vertices.
            (
                head.replace("vertex 3", "vertex 4611686018427387904") + "end_header\n",
                body.clone(),
                "4611686018427387904 items",
            ),
            // A float list count of 1e300.
            (
                format!(
                    "{head}element face 1\nproperty list double int vertex_indices\nend_header\n"
                ),
                [&body[..], &1e300f64.to_le_bytes()[..]].concat(),
                "list length 1",
            ),
        ];
        for (header, data, expected) in cases {
            let bytes = [header.as_bytes(), &data[..]].concat();
            match parse_ply(&bytes, name) {
                Ok(mesh) => assert!(expected.is_empty(), "{expected}: {mesh:?}"),
                Err(e) => {
                    let text = e.to_string();
                    assert!(text.starts_with("meshes/000004.ply: "), "{text}");
                    assert!(!expected.is_empty() && text.contains(expected), "{text}");
                }
            }
        }
        let nan = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n\
            property float y\nproperty float z\nend_header\n0 nan 0\n";
        let text = parse_ply(nan.as_bytes(), name).unwrap_err().to_string();
        assert!(text.contains("coordinate y is non-finite (NaN)"), "{text}");
    }

    #[test]
    fn a_missing_file_is_an_io_error_naming_it() {
        let err = read_ply(Path::new("/nonexistent/vocap/mesh.ply")).expect_err("missing");
        assert!(
            err.to_string().contains("/nonexistent/vocap/mesh.ply"),
            "{err}"
        );
    }
}
