//! PLY reading and writing for segmented scenes (docs/formats.md "Scene PLY").
//!
//! A reader written for the scene format rather than a generic PLY crate: the body is parsed
//! with a fixed per-vertex layout straight from one buffer, and every malformed case maps to
//! one precise [`SceneError`]. Against `ply-rs-bw` it is faster and refuses what it should
//! (docs/architecture.md, "Reading PLY"; `tools/ply_compare.rs`).

use super::{LabelSidecar, Scene, SceneError, Segment};
use crate::geometry::Point;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// How the PLY body is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyEncoding {
    /// Whitespace-separated text, one vertex per line.
    Ascii,
    /// Packed binary, little endian.
    BinaryLittleEndian,
    /// Packed binary, big endian.
    BinaryBigEndian,
}

/// Scalar property types of the PLY spec.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Decodes one binary value.
    fn read(self, b: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if big { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => num!(i16, 2),
            Scalar::U16 => num!(u16, 2),
            Scalar::I32 => num!(i32, 4),
            Scalar::U32 => num!(u32, 4),
            Scalar::F32 => num!(f32, 4),
            Scalar::F64 => num!(f64, 8),
        }
    }
}

/// One declared property: a scalar, or a list with a count type and an item type.
#[derive(Clone, Debug)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// Parsed header: encoding, elements, segment names and camera.
struct Header {
    encoding: PlyEncoding,
    elements: Vec<Element>,
    names: BTreeMap<u32, (String, bool)>,
    camera: Option<Point>,
    body_start: usize,
}

/// Where each needed vertex property sits.
struct VertexLayout {
    x: usize,
    y: usize,
    z: usize,
    segment: usize,
    rgb: Option<[usize; 3]>,
    types: Vec<Scalar>,
}

/// Names of the per-point segment property, in the order looked for: this project's, then
/// those of Open3D-, ScanNet- and Replica-style exports.
pub const SEGMENT_PROPERTIES: [&str; 5] = ["segment", "instance", "instance_id", "label", "objectId"];

/// Reads a scene PLY file. When its header names no segment (no `comment segment` lines) and
/// a label sidecar `NAME.labels.json` lies beside it ([`LabelSidecar`]), the sidecar names
/// the segments and marks the environment.
pub fn read_ply(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io { path: path.display().to_string(), source })?;
    let (mut scene, named) = read_ply_bytes_named(&bytes)?;
    let sidecar = super::sidecar_path(path);
    if sidecar.is_file() {
        if named {
            scene.warnings.push(format!("{} ignored: the PLY header names its segments", sidecar.display()));
        } else {
            LabelSidecar::read(&sidecar)?.apply(&mut scene);
        }
    }
    Ok(scene)
}

/// Reads a scene PLY from memory.
pub fn read_ply_bytes(bytes: &[u8]) -> Result<Scene, SceneError> {
    read_ply_bytes_named(bytes).map(|(scene, _)| scene)
}

/// [`read_ply_bytes`], and whether the header named any segment.
fn read_ply_bytes_named(bytes: &[u8]) -> Result<(Scene, bool), SceneError> {
    let header = parse_header(bytes)?;
    let named = !header.names.is_empty();
    let vertex_index = header
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| SceneError::Header("no `element vertex`".into()))?;
    let layout = vertex_layout(&header.elements[vertex_index])?;
    let body = &bytes[header.body_start..];
    // Reserve no more vertices than the body can hold (each property takes at least a byte),
    // so a tiny file declaring a huge count cannot allocate gigabytes before it fails.
    let vertex_el = &header.elements[vertex_index];
    let capacity = vertex_el.count.min(body.len() / vertex_el.properties.len().max(1));
    let mut raw = RawVertices::with_capacity(capacity, layout.rgb.is_some());
    match header.encoding {
        PlyEncoding::Ascii => read_ascii_body(body, &header.elements, vertex_index, &layout, &mut raw)?,
        PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => read_binary_body(
            body,
            &header.elements,
            vertex_index,
            &layout,
            header.encoding == PlyEncoding::BinaryBigEndian,
            &mut raw,
        )?,
    }
    Ok((assemble(raw, header.names, header.camera), named))
}

/// Vertex data as read, before grouping by segment.
struct RawVertices {
    points: Vec<Point>,
    segments: Vec<u32>,
    colors: Option<Vec<[u8; 3]>>,
}

impl RawVertices {
    fn with_capacity(n: usize, rgb: bool) -> RawVertices {
        let n = n.min(1 << 26);
        RawVertices { points: Vec::with_capacity(n), segments: Vec::with_capacity(n), colors: rgb.then(|| Vec::with_capacity(n)) }
    }

    /// Validates and stores one vertex given its property values.
    fn push(&mut self, index: usize, values: &[f64], layout: &VertexLayout) -> Result<(), SceneError> {
        let (x, y, z) = (values[layout.x], values[layout.y], values[layout.z]);
        for v in [x, y, z] {
            if !v.is_finite() || v.abs() > f32::MAX as f64 {
                return Err(SceneError::NonFinite { index, value: format!("{v}") });
            }
        }
        let seg = values[layout.segment];
        if seg < 0.0 || seg > u32::MAX as f64 || seg.fract() != 0.0 || !seg.is_finite() {
            return Err(SceneError::BadValue { index, what: format!("segment id {seg} is not a non-negative integer") });
        }
        self.points.push(Point::new(x as f32, y as f32, z as f32));
        self.segments.push(seg as u32);
        if let (Some(colors), Some([r, g, b])) = (self.colors.as_mut(), layout.rgb) {
            let c = |v: f64| v.clamp(0.0, 255.0) as u8;
            colors.push([c(values[r]), c(values[g]), c(values[b])]);
        }
        Ok(())
    }
}

fn parse_header(bytes: &[u8]) -> Result<Header, SceneError> {
    let mut pos = 0usize;
    let next_line = |pos: &mut usize| -> Option<String> {
        if *pos >= bytes.len() {
            return None;
        }
        let rest = &bytes[*pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        *pos += (end + 1).min(rest.len());
        Some(String::from_utf8_lossy(&rest[..end]).trim_end_matches('\r').to_string())
    };
    match next_line(&mut pos) {
        Some(l) if l.trim() == "ply" => {}
        _ => return Err(SceneError::NotPly),
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut names = BTreeMap::new();
    let mut camera = None;
    loop {
        let Some(line) = next_line(&mut pos) else {
            return Err(SceneError::Header("missing `end_header`".into()));
        };
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] => {}
            ["end_header"] => break,
            ["format", f, _version] => {
                encoding = Some(match *f {
                    "ascii" => PlyEncoding::Ascii,
                    "binary_little_endian" => PlyEncoding::BinaryLittleEndian,
                    "binary_big_endian" => PlyEncoding::BinaryBigEndian,
                    other => return Err(SceneError::Header(format!("unknown format `{other}`"))),
                })
            }
            ["comment", "segment", rest @ ..] => {
                let (id, label, env) = match rest {
                    [id, label] => (id, label, false),
                    [id, label, "env"] => (id, label, true),
                    _ => return Err(SceneError::Header(format!("bad segment comment `{line}` (expected `comment segment <id> <label> [env]`)"))),
                };
                let id: u32 = id.parse().map_err(|_| SceneError::Header(format!("bad segment id in `{line}`")))?;
                if names.insert(id, (label.to_string(), env)).is_some() {
                    return Err(SceneError::Header(format!("segment {id} is named twice")));
                }
            }
            ["comment", "camera", x, y, z] => {
                let p = |s: &str| s.parse::<f32>().ok().filter(|v| v.is_finite());
                match (p(x), p(y), p(z)) {
                    (Some(x), Some(y), Some(z)) => camera = Some(Point::new(x, y, z)),
                    _ => return Err(SceneError::Header(format!("bad camera comment `{line}`"))),
                }
            }
            ["comment", ..] | ["obj_info", ..] => {}
            ["element", name, count] => {
                let count: usize = count.parse().map_err(|_| SceneError::Header(format!("bad element count in `{line}`")))?;
                elements.push(Element { name: name.to_string(), count, properties: Vec::new() });
            }
            ["property", "list", count, item, _name] => {
                let el = elements.last_mut().ok_or_else(|| SceneError::Header("property before any element".into()))?;
                let (Some(count), Some(item)) = (Scalar::parse(count), Scalar::parse(item)) else {
                    return Err(SceneError::Header(format!("unknown property type in `{line}`")));
                };
                if !count.is_integer() {
                    return Err(SceneError::Header(format!("list count type must be an integer type in `{line}`")));
                }
                el.properties.push(Property::List { count, item });
            }
            ["property", ty, name] => {
                let el = elements.last_mut().ok_or_else(|| SceneError::Header("property before any element".into()))?;
                let ty = Scalar::parse(ty).ok_or_else(|| SceneError::Header(format!("unknown property type `{ty}`")))?;
                el.properties.push(Property::Scalar { name: name.to_string(), ty });
            }
            _ => return Err(SceneError::Header(format!("unexpected line `{line}`"))),
        }
    }
    let encoding = encoding.ok_or_else(|| SceneError::Header("missing `format` line".into()))?;
    Ok(Header { encoding, elements, names, camera, body_start: pos })
}

fn vertex_layout(el: &Element) -> Result<VertexLayout, SceneError> {
    let mut types = Vec::new();
    let find = |name: &str| {
        el.properties.iter().position(|p| matches!(p, Property::Scalar { name: n, .. } if n == name))
    };
    for p in &el.properties {
        match p {
            Property::Scalar { ty, .. } => types.push(*ty),
            Property::List { .. } => return Err(SceneError::Header("list properties on vertices are not supported".into())),
        }
    }
    let x = find("x").ok_or(SceneError::MissingCoordinate { property: "x" })?;
    let y = find("y").ok_or(SceneError::MissingCoordinate { property: "y" })?;
    let z = find("z").ok_or(SceneError::MissingCoordinate { property: "z" })?;
    let segment = SEGMENT_PROPERTIES.iter().find_map(|name| find(name)).ok_or(SceneError::MissingSegment)?;
    if !types[segment].is_integer() {
        return Err(SceneError::Header("the segment property must be an integer type".into()));
    }
    let rgb = match (find("red"), find("green"), find("blue")) {
        (Some(r), Some(g), Some(b)) => Some([r, g, b]),
        _ => None,
    };
    Ok(VertexLayout { x, y, z, segment, rgb, types })
}

fn read_ascii_body(
    body: &[u8],
    elements: &[Element],
    vertex_index: usize,
    layout: &VertexLayout,
    raw: &mut RawVertices,
) -> Result<(), SceneError> {
    let text = std::str::from_utf8(body).map_err(|_| SceneError::Header("ASCII body is not valid text".into()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    for (ei, el) in elements.iter().enumerate() {
        if ei != vertex_index {
            // Other elements (faces, ...) are skipped a line per item.
            for _ in 0..el.count {
                if lines.next().is_none() {
                    break;
                }
            }
            continue;
        }
        let n_props = layout.types.len();
        let mut values = vec![0.0f64; n_props];
        for index in 0..el.count {
            let Some(line) = lines.next() else {
                return Err(SceneError::VertexCount { declared: el.count, found: index });
            };
            let mut fields = line.split_ascii_whitespace();
            for (k, v) in values.iter_mut().enumerate() {
                let field = fields.next().ok_or_else(|| SceneError::BadValue {
                    index,
                    what: format!("expected {n_props} values, found {k}"),
                })?;
                *v = parse_number(field).ok_or_else(|| SceneError::BadValue {
                    index,
                    what: format!("`{field}` is not a number"),
                })?;
            }
            if fields.next().is_some() {
                return Err(SceneError::BadValue { index, what: format!("more than {n_props} values on the line") });
            }
            raw.push(index, &values, layout)?;
        }
    }
    if elements.len() == vertex_index + 1 && lines.next().is_some() {
        return Err(SceneError::TrailingData { declared: elements[vertex_index].count });
    }
    Ok(())
}

/// Parses a number, accepting the textual forms of non-finite values so they can be reported.
fn parse_number(s: &str) -> Option<f64> {
    s.parse::<f64>().ok()
}

fn read_binary_body(
    body: &[u8],
    elements: &[Element],
    vertex_index: usize,
    layout: &VertexLayout,
    big: bool,
    raw: &mut RawVertices,
) -> Result<(), SceneError> {
    let mut pos = 0usize;
    for (ei, el) in elements.iter().enumerate() {
        if ei != vertex_index {
            pos = skip_binary_element(body, pos, el, big)?;
            continue;
        }
        let stride: usize = layout.types.iter().map(|t| t.size()).sum();
        let offsets: Vec<usize> = layout.types.iter().scan(0, |o, t| { let cur = *o; *o += t.size(); Some(cur) }).collect();
        let available = body.len().saturating_sub(pos) / stride.max(1);
        if available < el.count {
            return Err(SceneError::VertexCount { declared: el.count, found: available });
        }
        let mut values = vec![0.0f64; layout.types.len()];
        for index in 0..el.count {
            let rec = &body[pos + index * stride..pos + (index + 1) * stride];
            for (k, v) in values.iter_mut().enumerate() {
                *v = layout.types[k].read(&rec[offsets[k]..], big);
            }
            raw.push(index, &values, layout)?;
        }
        pos += el.count * stride;
    }
    if pos < body.len() && elements.len() == vertex_index + 1 {
        return Err(SceneError::TrailingData { declared: elements[vertex_index].count });
    }
    Ok(())
}

fn skip_binary_element(body: &[u8], mut pos: usize, el: &Element, big: bool) -> Result<usize, SceneError> {
    let truncated = || SceneError::Header(format!("binary body ends inside element `{}`", el.name));
    if el.properties.is_empty() {
        // Items of zero bytes: nothing to skip, however large the count.
        return Ok(pos);
    }
    for _ in 0..el.count {
        for p in &el.properties {
            let size = match p {
                Property::Scalar { ty, .. } => Some(ty.size()),
                Property::List { count, item } => {
                    let bytes = body.get(pos..pos.saturating_add(count.size())).ok_or_else(truncated)?;
                    let n = count.read(bytes, big);
                    // Integer count types only (checked in the header); a negative or
                    // absurd count cannot fit in the body.
                    if !(0.0..=body.len() as f64).contains(&n) {
                        return Err(truncated());
                    }
                    (n as usize).checked_mul(item.size()).and_then(|b| b.checked_add(count.size()))
                }
            };
            pos = size.and_then(|sz| pos.checked_add(sz)).ok_or_else(truncated)?;
            if pos > body.len() {
                return Err(truncated());
            }
        }
    }
    Ok(pos)
}

/// Groups raw vertices into segments, naming unnamed ids `segment_<id>` and repeated object
/// labels `<label>_2`, ... ([`Scene::with_unique_labels`]), each with a warning.
fn assemble(raw: RawVertices, names: BTreeMap<u32, (String, bool)>, camera: Option<Point>) -> Scene {
    let mut by_id: BTreeMap<u32, Segment> = BTreeMap::new();
    let mut warnings = Vec::new();
    for (id, (label, is_env)) in &names {
        by_id.insert(*id, Segment { id: *id, label: label.clone(), is_env: *is_env, points: Vec::new(), colors: raw.colors.as_ref().map(|_| Vec::new()) });
    }
    for (i, (p, id)) in raw.points.iter().zip(&raw.segments).enumerate() {
        let seg = by_id.entry(*id).or_insert_with(|| {
            warnings.push(format!("segment {id} has points but no `comment segment` line; naming it segment_{id}"));
            Segment { id: *id, label: format!("segment_{id}"), is_env: false, points: Vec::new(), colors: raw.colors.as_ref().map(|_| Vec::new()) }
        });
        seg.points.push(*p);
        if let (Some(dst), Some(src)) = (seg.colors.as_mut(), raw.colors.as_ref()) {
            dst.push(src[i]);
        }
    }
    Scene { segments: by_id.into_values().collect(), camera, warnings }.with_unique_labels()
}

/// Writes a scene as PLY in the given encoding (colours included when every segment has them).
pub fn write_ply(path: impl AsRef<Path>, scene: &Scene, encoding: PlyEncoding) -> Result<(), SceneError> {
    let path = path.as_ref();
    let io = |source| SceneError::Io { path: path.display().to_string(), source };
    let bytes = ply_bytes(scene, encoding);
    crate::scene::write_atomically(path, &bytes).map_err(io)
}

/// The PLY bytes of a scene.
pub fn ply_bytes(scene: &Scene, encoding: PlyEncoding) -> Vec<u8> {
    let with_rgb = !scene.segments.is_empty() && scene.segments.iter().all(|s| s.colors.as_ref().is_some_and(|c| c.len() == s.points.len()));
    let n: usize = scene.segments.iter().map(|s| s.points.len()).sum();
    let mut out = Vec::with_capacity(64 + n * 24);
    let format = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    };
    let _ = writeln!(out, "ply\nformat {format} 1.0");
    for s in &scene.segments {
        let _ = writeln!(out, "comment segment {} {}{}", s.id, s.label, if s.is_env { " env" } else { "" });
    }
    if let Some(c) = scene.camera {
        let _ = writeln!(out, "comment camera {} {} {}", c.x, c.y, c.z);
    }
    let _ = writeln!(out, "element vertex {n}\nproperty float x\nproperty float y\nproperty float z");
    if with_rgb {
        let _ = writeln!(out, "property uchar red\nproperty uchar green\nproperty uchar blue");
    }
    let _ = writeln!(out, "property uint segment\nend_header");
    for s in &scene.segments {
        for (i, p) in s.points.iter().enumerate() {
            let rgb = if with_rgb { s.colors.as_ref().and_then(|c| c.get(i)).copied() } else { None };
            match encoding {
                PlyEncoding::Ascii => {
                    let _ = write!(out, "{} {} {}", p.x, p.y, p.z);
                    if let Some([r, g, b]) = rgb {
                        let _ = write!(out, " {r} {g} {b}");
                    }
                    let _ = writeln!(out, " {}", s.id);
                }
                PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => {
                    let big = encoding == PlyEncoding::BinaryBigEndian;
                    for v in [p.x, p.y, p.z] {
                        out.extend_from_slice(&if big { v.to_be_bytes() } else { v.to_le_bytes() });
                    }
                    if let Some(c) = rgb {
                        out.extend_from_slice(&c);
                    }
                    let id: u32 = s.id;
                    out.extend_from_slice(&if big { id.to_be_bytes() } else { id.to_le_bytes() });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_scene() -> Scene {
        Scene {
            segments: vec![
                Segment { id: 0, label: "shelf".into(), is_env: true, points: vec![Point::new(0.5, 0.0, 0.0), Point::new(0.9, -0.3, 0.0)], colors: Some(vec![[10, 20, 30], [1, 2, 3]]) },
                Segment { id: 3, label: "mustard_bottle".into(), is_env: false, points: vec![Point::new(0.6, 0.1, 0.05), Point::new(0.61, 0.12, 0.2)], colors: Some(vec![[255, 200, 0], [250, 190, 0]]) },
            ],
            camera: Some(Point::new(-0.5, 0.0, 0.6)),
            warnings: vec![],
        }
    }

    #[test]
    fn repeated_object_labels_are_read_apart_with_a_warning() {
        let text = "ply\nformat ascii 1.0\ncomment segment 0 shelf env\ncomment segment 1 mug\ncomment segment 2 mug\ncomment segment 3 mug_2\ncomment segment 4 mug\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nproperty int segment\nend_header\n0 0 0 0\n0 0 0 1\n0 0 0 2\n0 0 0 3\n0 0 0 4\n";
        let scene = read_ply_bytes(text.as_bytes()).unwrap();
        let labels: Vec<&str> = scene.segments.iter().map(|s| s.label.as_str()).collect();
        // `mug_2` is taken by segment 3, so the repeats take the next free suffixes.
        assert_eq!(labels, ["shelf", "mug", "mug_3", "mug_2", "mug_4"]);
        assert_eq!(scene.warnings.len(), 2, "{:?}", scene.warnings);
        assert!(scene.warnings[0].contains("segment 2") && scene.warnings[0].contains("`mug_3`"), "{:?}", scene.warnings);
        assert!(scene.validate().is_err(), "too few points, but no duplicate label");
        assert!(!matches!(scene.validate(), Err(SceneError::DuplicateLabel(_))));
    }

    #[test]
    fn round_trips_in_all_encodings() {
        let scene = sample_scene();
        for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
            let bytes = ply_bytes(&scene, enc);
            let back = read_ply_bytes(&bytes).unwrap();
            assert_eq!(back, scene, "{enc:?}");
        }
    }

    #[test]
    fn unnamed_segment_gets_default_label_and_warning() {
        let text = "ply\nformat ascii 1.0\ncomment segment 0 shelf env\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty int segment\nend_header\n0 0 0 0\n1 1 1 7\n";
        let scene = read_ply_bytes(text.as_bytes()).unwrap();
        assert_eq!(scene.by_id(7).unwrap().label, "segment_7");
        assert_eq!(scene.warnings.len(), 1);
    }

    #[test]
    fn skips_face_elements_in_binary() {
        let mut scene = sample_scene();
        scene.segments[0].colors = None;
        let mut bytes = ply_bytes(&scene, PlyEncoding::BinaryLittleEndian);
        // Insert an `element face 1` with one triangle after the vertices.
        let header_end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap();
        bytes.splice(header_end..header_end, b"element face 1\nproperty list uchar int vertex_indices\n".iter().copied());
        bytes.push(3);
        for i in 0..3i32 {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
        let back = read_ply_bytes(&bytes).unwrap();
        assert_eq!(back.segments.len(), 2);
    }
}
