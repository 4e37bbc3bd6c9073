//! Real scanned objects (YCB, CC BY 4.0; `assets/ycb/NOTICE.md`), embedded in the binary so
//! that an installed planner knows the same shapes as the source tree.
//!
//! Each asset is a closed, decimated surface `assets/ycb/<label>.ply` (binary little-endian
//! PLY: float x, y, z vertices and triangle faces, centred on the centre of mass, z up as
//! scanned), an optional convex decomposition `<label>.hulls.json` for concave objects, and a
//! row of `assets/ycb/objects.json` (group, mass). `scripts/process_ycb.py` makes them.

use super::mesh::Mesh;
use crate::geometry::Point;
use serde::Deserialize;
use std::sync::OnceLock;

/// Which objects may see a scanned shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanGroup {
    /// A shape the planner knows by name (the catalogue's known shape).
    Catalogue,
    /// A shape seen only in generated training data, as an object the planner does not know.
    Training,
    /// A shape in no training data and no catalogue: the real-scan evaluation's unseen objects.
    LeaveOut,
}

/// One row of `objects.json`.
#[derive(Clone, Debug, Deserialize)]
pub struct ScanInfo {
    /// The label the project uses (`mustard_bottle`, `plum`).
    pub label: String,
    /// The YCB object id it comes from (`006_mustard_bottle`).
    pub ycb_id: String,
    /// Who may see it.
    pub group: ScanGroup,
    /// The real object's mass (kg).
    pub mass_kg: f32,
}

#[derive(Deserialize)]
struct ScanIndex {
    objects: Vec<ScanInfo>,
}

/// A scanned shape: its row, surface and, for concave objects, convex pieces.
pub struct Scan {
    /// Label, group and mass.
    pub info: ScanInfo,
    /// The closed surface (object frame: origin at the centre of mass).
    pub mesh: Mesh,
    /// Convex collision pieces (points of each), `None` for objects whose hull is the collider.
    pub pieces: Option<Vec<Vec<Point>>>,
}

/// The embedded asset files: label, PLY bytes, convex pieces (JSON) where the object has them.
macro_rules! assets {
    ($($label:literal $(+ $hulls:ident)?),* $(,)?) => {
        &[$(($label, include_bytes!(concat!("../../assets/ycb/", $label, ".ply")), assets!(@hulls $label $($hulls)?))),*]
    };
    (@hulls $label:literal hulls) => { Some(include_str!(concat!("../../assets/ycb/", $label, ".hulls.json"))) };
    (@hulls $label:literal) => { None };
}

const INDEX: &str = include_str!("../../assets/ycb/objects.json");

#[allow(clippy::type_complexity)]
const FILES: &[(&str, &[u8], Option<&str>)] = assets![
    "master_chef_can", "cracker_box", "sugar_box", "tomato_soup_can", "mustard_bottle", "tuna_fish_can",
    "pudding_box", "gelatin_box", "potted_meat_can", "banana" + hulls, "apple", "orange", "bleach_cleanser",
    "bowl" + hulls, "mug" + hulls, "wood_block", "foam_brick",
    "golf_ball", "strawberry", "marker", "screwdriver" + hulls, "baseball", "tumbler" + hulls, "toy_brick" + hulls,
    "plum", "softball", "racquetball", "stacking_cup" + hulls, "duplo" + hulls, "toy_blocks",
];

/// Every embedded scan, in `objects.json` order (parsed once). Internal invariant: the embedded
/// assets are valid (a unit test reads every one).
pub fn scans() -> &'static [Scan] {
    static SCANS: OnceLock<Vec<Scan>> = OnceLock::new();
    SCANS.get_or_init(|| {
        let index: ScanIndex = serde_json::from_str(INDEX).expect("assets/ycb/objects.json parses"); // invariant: embedded file, tested
        index
            .objects
            .into_iter()
            .map(|info| {
                let (_, ply, hulls) = FILES.iter().find(|(l, _, _)| *l == info.label).expect("every objects.json row has embedded files"); // invariant: tested
                let mesh = read_mesh_ply(ply).unwrap_or_else(|e| panic!("assets/ycb/{}.ply: {e}", info.label)); // invariant: tested
                let pieces = hulls.map(|h| {
                    let raw: Vec<Vec<[f32; 3]>> = serde_json::from_str(h).expect("hulls.json parses"); // invariant: tested
                    raw.into_iter().map(|p| p.into_iter().map(|[x, y, z]| Point::new(x, y, z)).collect()).collect()
                });
                Scan { info, mesh, pieces }
            })
            .collect()
    })
}

/// The scan with this label.
pub fn scan(label: &str) -> Option<&'static Scan> {
    scans().iter().find(|s| s.info.label == label)
}

/// Reads a triangle mesh from binary little-endian PLY bytes with `float x, y, z` vertices and
/// `list uchar int` faces (the layout `scripts/process_ycb.py` writes).
pub fn read_mesh_ply(bytes: &[u8]) -> Result<Mesh, String> {
    const END: &[u8] = b"end_header\n";
    let end = bytes.windows(END.len()).position(|w| w == END).ok_or("no end_header")? + END.len();
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "header is not text")?;
    let expect = ["format binary_little_endian 1.0", "property float x", "property float y", "property float z", "property list uchar int vertex_indices"];
    if let Some(missing) = expect.iter().find(|l| !header.lines().any(|h| h.trim() == **l)) {
        return Err(format!("header lacks `{missing}`"));
    }
    let count = |element: &str| -> Result<usize, String> {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {element} ")))
            .and_then(|n| n.trim().parse().ok())
            .ok_or(format!("no `element {element} N` line"))
    };
    let (nv, nf) = (count("vertex")?, count("face")?);
    let body = &bytes[end..];
    if body.len() != nv * 12 + nf * 13 {
        return Err(format!("body is {} bytes, expected {} for {nv} vertices and {nf} triangles", body.len(), nv * 12 + nf * 13));
    }
    let f32_at = |o: usize| f32::from_le_bytes([body[o], body[o + 1], body[o + 2], body[o + 3]]);
    let vertices = (0..nv).map(|i| Point::new(f32_at(i * 12), f32_at(i * 12 + 4), f32_at(i * 12 + 8))).collect();
    let mut triangles = Vec::with_capacity(nf);
    for k in 0..nf {
        let o = nv * 12 + k * 13;
        if body[o] != 3 {
            return Err(format!("face {k} has {} vertices, not 3", body[o]));
        }
        let idx = |j: usize| i32::from_le_bytes([body[o + 1 + 4 * j], body[o + 2 + 4 * j], body[o + 3 + 4 * j], body[o + 4 + 4 * j]]);
        let t = [idx(0), idx(1), idx(2)];
        if t.iter().any(|&i| i < 0 || i as usize >= nv) {
            return Err(format!("face {k} indexes a vertex out of range"));
        }
        triangles.push(t.map(|i| i as u32));
    }
    Ok(Mesh { vertices, triangles })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scan_is_a_closed_centred_surface() {
        assert_eq!(scans().len(), FILES.len(), "objects.json and the embedded files list the same objects");
        for s in scans() {
            assert!(s.mesh.is_closed(), "{} is not closed", s.info.label);
            assert!(s.mesh.volume() > 0.0, "{}", s.info.label);
            assert!(s.mesh.center_of_mass().coords.norm() < 1e-3, "{} not centred", s.info.label);
            assert!(s.info.mass_kg > 0.0);
            if let Some(p) = &s.pieces {
                assert!(p.iter().all(|piece| piece.len() >= 4), "{}", s.info.label);
            }
        }
    }

    #[test]
    fn groups_are_disjoint_and_the_leave_out_set_is_not_empty() {
        let of = |g: ScanGroup| scans().iter().filter(|s| s.info.group == g).count();
        assert!(of(ScanGroup::LeaveOut) >= 5);
        assert!(of(ScanGroup::Catalogue) >= 15);
        let mut ids: Vec<&str> = scans().iter().map(|s| s.info.ycb_id.as_str()).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), scans().len(), "one YCB object per label");
    }

    #[test]
    fn malformed_ply_is_an_error() {
        assert!(read_mesh_ply(b"ply\nend_header\n").unwrap_err().contains("binary_little_endian"));
        let ply = &FILES[0].1[..];
        assert!(read_mesh_ply(&ply[..ply.len() - 1]).unwrap_err().contains("bytes"));
    }
}
