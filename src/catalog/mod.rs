//! The object catalogue: household objects with names, synonyms, categories, mass, a parry
//! collider and stable poses. The planner knows the catalogue's objects by name: perception
//! and the known-shape settle use their shapes, and the pose model gives each name a label
//! slot; segment labels map to catalogue names by [`label_lookups`].
//!
//! A catalogue object's shape is built in code (lofts, revolves, tubes, boxes) to the real
//! object's size. The simulator's [`library`] holds more shapes than the catalogue: the real
//! scans ([`scan`], YCB) of the catalogue's objects, scans meant for training data only, and
//! leave-out scans that only the real-scan evaluation uses, as objects no catalogue holds.
//!
//! Object frame: origin at the centre of mass, z up in the object's canonical upright pose
//! (procedural boxes and bottles standing, the banana lying flat; a scan's axes as scanned).

pub mod mesh;
pub mod scan;
pub mod stable;

pub use mesh::Mesh;

use mesh::{cuboid, ering, loft, ring, swept_tube, LoftLayout, Ring};
use stable::{stable_poses_within, StablePose, COPLANAR_COS, SCAN_COPLANAR_COS};
use crate::geometry::convert::to_glam;
use crate::geometry::{Point, Vec3};
use parry3d::mass_properties::MassProperties;
use parry3d::math::{Pose, Vector};
use parry3d::shape::{SharedShape, TriMesh};
use std::f32::consts::PI;
use std::sync::OnceLock;

/// Angular resolution of round objects (vertices per ring).
const ROUND_SEGMENTS: u32 = 32;
/// Angular resolution of hollow objects (bowl, mug), a multiple of their collider sectors.
const HOLLOW_SEGMENTS: u32 = 48;
/// Convex collider pieces around a hollow object's wall.
const HOLLOW_SECTORS: u32 = 16;
/// Millimetres per metre (the issue gives dimensions in mm).
const MM: f32 = 0.001;

/// Where a shape comes from and who may see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeSource {
    /// Built in code: the catalogue's shape.
    Procedural,
    /// A real scan ([`scan`]) in the given group.
    Scan(scan::ScanGroup),
}

/// One catalog object.
pub struct CatalogObject {
    /// snake_case label (`mustard_bottle`).
    pub name: &'static str,
    /// Unique id of the shape in the [`library`]: the name for catalogue shapes, `scan:<label>`
    /// for scans (truth sidecars record it).
    pub shape_id: &'static str,
    /// Where the shape comes from.
    pub source: ShapeSource,
    /// Words a user may call it by (`mustard`, `bottle`).
    pub synonyms: &'static [&'static str],
    /// Category words (`bottle`, `condiment`).
    pub categories: &'static [&'static str],
    /// Density (kg/m³): the real object's mass over the scan's volume, or for procedural
    /// shapes chosen so the mass is near the real object's.
    pub density: f32,
    /// Mass (kg) = density × mesh volume.
    pub mass: f32,
    /// Mesh volume (m³).
    pub volume: f32,
    /// Display colour.
    pub color: [u8; 3],
    /// Closed mesh in the object frame (origin at the centre of mass).
    pub mesh: Mesh,
    /// Collider for exact overlap tests: convex hull, or a compound of convex pieces for
    /// concave objects.
    pub collider: SharedShape,
    /// Collider for the rapier settle: like `collider`, but round objects are split into
    /// wedges so that no face has more than 4 vertices (parry's contact generation keeps only
    /// a face's first 4 vertices, which makes a can rock on a corner of its lid).
    pub physics_collider: SharedShape,
    /// Whether the collider is a single convex hull.
    pub convex: bool,
    /// Mass properties of the collider scaled to `mass` (for rapier).
    pub mass_properties: MassProperties,
    /// Exact mesh as a parry trimesh (ray casting).
    pub trimesh: SharedShape,
    /// Stable resting poses, most probable first.
    pub stable_poses: Vec<StablePose>,
    /// Radius of the smallest origin-centred sphere holding the mesh.
    pub bounding_radius: f32,
}

impl std::fmt::Debug for CatalogObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CatalogObject")
            .field("name", &self.name)
            .field("mass", &self.mass)
            .field("volume", &self.volume)
            .field("vertices", &self.mesh.vertices.len())
            .field("stable_poses", &self.stable_poses.len())
            .finish()
    }
}

/// Geometry description before centring: the mesh, the point sets of convex collider pieces
/// (`None` = the convex hull of the whole mesh) and of the physics pieces (`None` = as the
/// collider).
struct Shape {
    mesh: Mesh,
    pieces: Option<Vec<Vec<Point>>>,
    physics: Option<Vec<Vec<Point>>>,
}

struct Spec {
    name: &'static str,
    synonyms: &'static [&'static str],
    categories: &'static [&'static str],
    density: f32,
    color: [u8; 3],
    build: fn() -> Shape,
}

const SPECS: &[Spec] = &[
    Spec { name: "master_chef_can", synonyms: &["coffee", "can", "chef", "tin"], categories: &["can", "food"], density: 365.0, color: [30, 80, 160], build: || can(102.0, 139.0) },
    Spec { name: "cracker_box", synonyms: &["cracker", "crackers", "box"], categories: &["box", "food"], density: 207.0, color: [200, 40, 30], build: || boxy(60.0, 158.0, 210.0) },
    Spec { name: "sugar_box", synonyms: &["sugar", "box"], categories: &["box", "food"], density: 868.0, color: [230, 220, 80], build: || boxy(38.0, 89.0, 175.0) },
    Spec { name: "tomato_soup_can", synonyms: &["soup", "tomato", "can", "tin"], categories: &["can", "food"], density: 1010.0, color: [190, 30, 40], build: || can(66.0, 101.0) },
    Spec { name: "mustard_bottle", synonyms: &["mustard", "bottle"], categories: &["bottle", "condiment"], density: 700.0, color: [240, 200, 20], build: mustard },
    Spec { name: "tuna_fish_can", synonyms: &["tuna", "fish", "can", "tin"], categories: &["can", "food"], density: 913.0, color: [150, 150, 160], build: || can(85.0, 33.0) },
    Spec { name: "pudding_box", synonyms: &["pudding", "box"], categories: &["box", "food"], density: 545.0, color: [120, 70, 40], build: || boxy(35.0, 110.0, 89.0) },
    Spec { name: "gelatin_box", synonyms: &["gelatin", "jello", "box"], categories: &["box", "food"], density: 558.0, color: [220, 60, 120], build: || boxy(28.0, 85.0, 73.0) },
    Spec { name: "potted_meat_can", synonyms: &["meat", "spam", "potted", "can", "tin"], categories: &["can", "food"], density: 930.0, color: [60, 90, 170], build: || boxy(50.0, 97.0, 82.0) },
    Spec { name: "banana", synonyms: &["banana"], categories: &["fruit", "food"], density: 600.0, color: [250, 220, 60], build: banana },
    Spec { name: "apple", synonyms: &["apple"], categories: &["fruit", "food"], density: 320.0, color: [200, 20, 20], build: || fruit(75.0, 0.93) },
    Spec { name: "orange", synonyms: &["orange"], categories: &["fruit", "food"], density: 230.0, color: [250, 140, 0], build: || fruit(73.0, 1.0) },
    Spec { name: "bowl", synonyms: &["bowl", "dish"], categories: &["dish", "container", "kitchenware"], density: 1100.0, color: [200, 30, 30], build: bowl },
    Spec { name: "mug", synonyms: &["mug", "cup"], categories: &["cup", "kitchenware"], density: 1200.0, color: [200, 40, 40], build: mug },
    Spec { name: "bleach_cleanser", synonyms: &["bleach", "cleanser", "bottle", "cleaner"], categories: &["bottle", "cleaning"], density: 1050.0, color: [240, 240, 250], build: bleach },
    Spec { name: "wood_block", synonyms: &["wood", "block", "wooden"], categories: &["block", "toy"], density: 504.0, color: [190, 150, 90], build: || boxy(85.0, 85.0, 200.0) },
    Spec { name: "foam_brick", synonyms: &["foam", "brick"], categories: &["block", "toy"], density: 150.0, color: [220, 50, 50], build: || boxy(50.0, 75.0, 50.0) },
];

/// Colours of scanned objects outside the catalogue (the scans carry none), by library order.
const SCAN_COLORS: [[u8; 3]; 6] = [[120, 60, 160], [40, 160, 120], [230, 120, 40], [70, 130, 200], [200, 200, 200], [160, 90, 60]];

/// The catalogue: the objects the planner knows by name (built once, on first use).
pub fn catalog() -> &'static [CatalogObject] {
    static CATALOG: OnceLock<Vec<CatalogObject>> = OnceLock::new();
    CATALOG.get_or_init(|| {
        SPECS
            .iter()
            .map(|spec| {
                let looks = Looks { name: spec.name, shape_id: spec.name, synonyms: spec.synonyms, categories: spec.categories, color: spec.color };
                build_object(looks, ShapeSource::Procedural, (spec.build)(), Density::Uniform(spec.density))
            })
            .collect()
    })
}

/// Every shape the simulator may place: the catalogue first (same indices as [`catalog`]),
/// then every scan ([`scan::scans`] order). A scan of a catalogue object carries the
/// catalogue's name, synonyms and colour, so a scene of it reads like one of the catalogue's.
pub fn library() -> &'static [&'static CatalogObject] {
    static LIBRARY: OnceLock<Vec<&'static CatalogObject>> = OnceLock::new();
    LIBRARY.get_or_init(|| {
        let mut all: Vec<&'static CatalogObject> = catalog().iter().collect();
        let mut others = 0;
        for s in scan::scans() {
            let name = s.info.label.as_str();
            let id: &'static str = Box::leak(format!("scan:{name}").into_boxed_str());
            let looks = match lookup(name) {
                Some(known) => Looks { name: known.name, shape_id: id, synonyms: known.synonyms, categories: known.categories, color: known.color },
                None => {
                    others += 1;
                    Looks { name, shape_id: id, synonyms: &[], categories: &[], color: SCAN_COLORS[(others - 1) % SCAN_COLORS.len()] }
                }
            };
            let shape = Shape { mesh: s.mesh.clone(), pieces: s.pieces.clone(), physics: None };
            all.push(Box::leak(Box::new(build_object(looks, ShapeSource::Scan(s.info.group), shape, Density::FromMass(s.info.mass_kg)))));
        }
        all
    })
}

/// Library indices of the shapes from `source`.
pub fn library_indices(source: ShapeSource) -> Vec<usize> {
    library().iter().enumerate().filter(|(_, o)| o.source == source).map(|(i, _)| i).collect()
}

/// The library index of the shape with this [`CatalogObject::shape_id`].
pub fn library_index(shape_id: &str) -> Option<usize> {
    library().iter().position(|o| o.shape_id == shape_id)
}

/// The catalog object with this exact snake_case name.
pub fn lookup(name: &str) -> Option<&'static CatalogObject> {
    catalog().iter().find(|o| o.name == name)
}

/// Index of the catalog object with this exact name.
pub fn index_of(name: &str) -> Option<usize> {
    catalog().iter().position(|o| o.name == name)
}

/// What a catalogue entry is called and how it looks.
struct Looks {
    name: &'static str,
    shape_id: &'static str,
    synonyms: &'static [&'static str],
    categories: &'static [&'static str],
    color: [u8; 3],
}

/// How an object's mass follows from its shape.
enum Density {
    /// Uniform density (kg/m³): mass = density × volume.
    Uniform(f32),
    /// The real object's mass (kg): density = mass / volume.
    FromMass(f32),
}

fn build_object(looks: Looks, source: ShapeSource, shape: Shape, density: Density) -> CatalogObject {
    let Shape { mut mesh, pieces, physics } = shape;
    // Centre the frame on the centre of mass.
    let com = mesh.center_of_mass();
    mesh.translate(-com.coords);
    let volume = mesh.volume();
    let (density, mass) = match density {
        Density::Uniform(d) => (d, d * volume),
        Density::FromMass(m) => (m / volume, m),
    };
    let verts: Vec<Vector> = mesh.vertices.iter().map(to_glam).collect();
    let compound_of = |ps: &Vec<Vec<Point>>| -> SharedShape {
        let parts: Vec<(Pose, SharedShape)> = ps
            .iter()
            .filter_map(|p| {
                let pts: Vec<Vector> = p.iter().map(|q| to_glam(&(q - com.coords))).collect();
                convex_collider(&pts)
            })
            .map(|s| (Pose::IDENTITY, s))
            .collect();
        SharedShape::compound(parts)
    };
    let convex = pieces.is_none();
    let collider = match &pieces {
        // Internal invariant: every catalog mesh is a non-degenerate solid, so its hull exists.
        None => convex_collider(&verts).expect("catalog mesh has a convex hull"), // invariant: closed meshes with volume (built in code or tested assets)
        Some(ps) => compound_of(ps),
    };
    let physics_collider = match &physics {
        None => collider.clone(),
        Some(ps) => compound_of(ps),
    };
    // Mass properties from the exact mesh. Procedural shapes use the diagonal of the tensor
    // (they are symmetric enough that the object axes are principal, and parry's
    // eigen-decomposition gave arbitrary frames for their repeated moments); a scan uses the
    // full tensor unless its axes are principal too.
    let inertia = mesh.inertia(density);
    let off_diagonal = inertia[(0, 1)].abs().max(inertia[(0, 2)].abs()).max(inertia[(1, 2)].abs());
    let principal = source == ShapeSource::Procedural || off_diagonal <= PRINCIPAL_TOLERANCE * inertia.diagonal().max();
    let mass_properties = if principal {
        MassProperties::new(Vector::ZERO, mass, Vector::new(inertia[(0, 0)], inertia[(1, 1)], inertia[(2, 2)]))
    } else {
        MassProperties::with_inertia_matrix(Vector::ZERO, mass, parry3d::math::Matrix::from_cols_array_2d(&[
            [inertia[(0, 0)], inertia[(1, 0)], inertia[(2, 0)]],
            [inertia[(0, 1)], inertia[(1, 1)], inertia[(2, 1)]],
            [inertia[(0, 2)], inertia[(1, 2)], inertia[(2, 2)]],
        ]))
    };
    // Internal invariant: builders produce non-empty, index-valid meshes.
    let trimesh = SharedShape::new(TriMesh::new(verts.clone(), mesh.triangles.clone()).expect("catalog mesh is a valid trimesh")); // invariant: closed meshes built in code
    let coplanar = if matches!(source, ShapeSource::Scan(_)) { SCAN_COPLANAR_COS } else { COPLANAR_COS };
    let stable = stable_poses_within(&mesh, &Point::origin(), coplanar);
    let bounding_radius = mesh.vertices.iter().map(|v| v.coords.norm()).fold(0.0, f32::max);
    CatalogObject {
        name: looks.name,
        shape_id: looks.shape_id,
        source,
        synonyms: looks.synonyms,
        categories: looks.categories,
        density,
        mass,
        volume,
        color: looks.color,
        mesh,
        collider,
        physics_collider,
        convex,
        mass_properties,
        trimesh,
        stable_poses: stable,
        bounding_radius,
    }
}

/// Off-diagonal inertia below this share of the largest moment counts as zero (object axes
/// principal).
const PRINCIPAL_TOLERANCE: f32 = 1e-3;

/// Cosine above which a hull vertex's incident triangles count as one flat facet.
const FLAT_VERTEX_COS: f32 = 0.999_99;

/// Convex hull collider of `points`, without vertices that lie inside a flat hull facet
/// (such as the centre of a can's lid). Left in, rapier's contact generation may pick that
/// single vertex as the whole contact and the object rocks on it instead of resting on the face.
pub fn convex_collider(points: &[Vector]) -> Option<SharedShape> {
    let (hv, ht) = parry3d::transformation::try_convex_hull(points).ok()?;
    let mut normals: Vec<Vec<Vector>> = vec![Vec::new(); hv.len()];
    for t in &ht {
        let [a, b, c] = t.map(|i| hv[i as usize]);
        let n = (b - a).cross(c - a).normalize_or_zero();
        for &i in t {
            normals[i as usize].push(n);
        }
    }
    let keep: Vec<Vector> = hv
        .iter()
        .zip(&normals)
        .filter(|(_, ns)| ns.first().is_none_or(|n0| ns.iter().any(|n| n.dot(*n0) < FLAT_VERTEX_COS)))
        .map(|(v, _)| *v)
        .collect();
    SharedShape::convex_hull(&keep)
}

fn shape(mesh: Mesh) -> Shape {
    Shape { mesh, pieces: None, physics: None }
}

/// Points of the listed mesh vertices.
fn points_of(mesh: &Mesh, idx: &[u32]) -> Vec<Point> {
    idx.iter().map(|&i| mesh.vertices[i as usize]).collect()
}

/// Splits a convex loft into angular wedges (two segments each): ring vertices of the sector
/// plus the axis point of every ring, so each wedge's outer faces have at most 4 vertices.
fn wedges(mesh: &Mesh, rings: &[Ring], lay: &LoftLayout) -> Vec<Vec<Point>> {
    let per = 2;
    (0..lay.segments / per)
        .map(|s| {
            let mut p = Vec::new();
            for (r, rg) in rings.iter().enumerate() {
                p.extend(points_of(mesh, &lay.ring_vertices(r, s * per, s * per + per)));
                p.push(Point::new(0.0, 0.0, rg.z));
            }
            p
        })
        .collect()
}

/// A convex loft with wedge physics pieces.
fn convex_loft(rings: &[Ring]) -> Shape {
    let (mesh, lay) = loft(rings, ROUND_SEGMENTS);
    let physics = Some(wedges(&mesh, rings, &lay));
    Shape { mesh, pieces: None, physics }
}

/// A box with edge lengths in mm (depth x, width y, height z).
fn boxy(dx: f32, dy: f32, dz: f32) -> Shape {
    shape(cuboid(dx * MM, dy * MM, dz * MM))
}

/// A can: diameter x height (mm) with 1 mm bevelled rims.
fn can(d: f32, h: f32) -> Shape {
    let (r, h, b) = (d * MM / 2.0, h * MM, 1.5 * MM);
    let rings = [ring(0.0, 0.0), ring(0.0, r - b), ring(b, r), ring(h - b, r), ring(h, r - b), ring(h, 0.0)];
    convex_loft(&rings)
}

/// A near-sphere of diameter `d` mm, squashed vertically by `squash`, with small flat spots
/// at the bottom and top (as real fruit has, and so that it can stand).
fn fruit(d: f32, squash: f32) -> Shape {
    let r = d * MM / 2.0;
    let n = 14;
    // The polar rings are cut flat at the first ring below/above the poles.
    let mut rings = Vec::new();
    for i in 1..n {
        let phi = PI * i as f32 / n as f32;
        rings.push(ring(-r * squash * phi.cos(), r * phi.sin()));
    }
    let (zb, zt) = (rings[0].z, rings[rings.len() - 1].z);
    rings.insert(0, ring(zb, 0.0));
    rings.push(ring(zt, 0.0));
    convex_loft(&rings)
}

/// Mustard bottle, 58 (x) x 95 (y) x 190 (z) mm: elliptical body, shoulder, cap and nozzle.
fn mustard() -> Shape {
    let (ax, ay) = (29.0 * MM, 47.5 * MM);
    let rings = [
        ering(0.0, 0.0, 0.0),
        ering(0.0, ax - 3.0 * MM, ay - 3.0 * MM),
        ering(4.0 * MM, ax, ay),
        ering(130.0 * MM, ax, ay),
        ering(150.0 * MM, 16.0 * MM, 18.0 * MM),
        ering(155.0 * MM, 14.0 * MM, 14.0 * MM),
        ering(178.0 * MM, 14.0 * MM, 14.0 * MM),
        ring(190.0 * MM, 4.0 * MM),
        ring(190.0 * MM, 0.0),
    ];
    convex_loft(&rings)
}

/// Bleach cleanser bottle, 65 (x) x 98 (y) x 250 (z) mm.
fn bleach() -> Shape {
    let (ax, ay) = (32.5 * MM, 49.0 * MM);
    let rings = [
        ering(0.0, 0.0, 0.0),
        ering(0.0, ax - 3.0 * MM, ay - 3.0 * MM),
        ering(5.0 * MM, ax, ay),
        ering(170.0 * MM, ax, ay),
        ering(205.0 * MM, 20.0 * MM, 24.0 * MM),
        ering(215.0 * MM, 16.0 * MM, 16.0 * MM),
        ering(250.0 * MM, 14.0 * MM, 14.0 * MM),
        ering(250.0 * MM, 0.0, 0.0),
    ];
    convex_loft(&rings)
}

/// A hollow body of revolution with a flat base: `outer` rings from the foot up to the rim and
/// `inner` rings from the rim down to the inner bottom, paired level by level (outer[j] with
/// inner[j], j = 0 at the bottom). Collider: a base disc plus, per wall band and angular sector,
/// the hull of that band's vertices.
fn hollow(outer: &[(f32, f32)], inner: &[(f32, f32)]) -> (Mesh, Vec<Vec<Point>>) {
    let levels = outer.len();
    let mut rings: Vec<Ring> = vec![ring(outer[0].1, 0.0)];
    rings.extend(outer.iter().map(|&(r, z)| ring(z, r)));
    rings.extend(inner.iter().rev().map(|&(r, z)| ring(z, r)));
    rings.push(ring(inner[0].1, 0.0));
    let (mesh, lay) = loft(&rings, HOLLOW_SEGMENTS);
    let outer_ring = |j: usize| 1 + j;
    let inner_ring = |j: usize| 1 + levels + (levels - 1 - j);
    let per = HOLLOW_SEGMENTS / HOLLOW_SECTORS;
    // Base: a square slab inscribed in the foot ring and the inner bottom ring, so that its
    // bottom face has exactly 4 vertices (see `physics_collider`).
    let inscribe = (PI / HOLLOW_SEGMENTS as f32).cos();
    let mut base = Vec::new();
    for &(r, z) in [outer[0], inner[0]].iter() {
        for q in 0..4 {
            let a = PI / 4.0 + PI / 2.0 * q as f32;
            base.push(Point::new(r * inscribe * a.cos(), r * inscribe * a.sin(), z));
        }
    }
    let mut pieces = vec![base];
    for s in 0..HOLLOW_SECTORS {
        let (k0, k1) = (s * per, s * per + per);
        for j in 0..levels - 1 {
            let mut p = Vec::new();
            for r in [outer_ring(j), outer_ring(j + 1), inner_ring(j), inner_ring(j + 1)] {
                p.extend(lay.ring_vertices(r, k0, k1));
            }
            pieces.push(points_of(&mesh, &p));
        }
    }
    (mesh, pieces)
}

/// Bowl, 159 mm across and 53 mm high, with 6 mm walls and a 90 mm foot.
fn bowl() -> Shape {
    let outer = [(45.0 * MM, 0.0), (68.0 * MM, 20.0 * MM), (79.5 * MM, 53.0 * MM)];
    let inner = [(40.0 * MM, 7.0 * MM), (62.0 * MM, 23.0 * MM), (73.5 * MM, 53.0 * MM)];
    let (mesh, pieces) = hollow(&outer, &inner);
    Shape { mesh, pieces: Some(pieces), physics: None }
}

/// Mug: 80 mm diameter, 82 mm high, 4 mm walls, 6 mm base, and a handle on +x.
fn mug() -> Shape {
    let (r, h, t) = (40.0 * MM, 82.0 * MM, 4.0 * MM);
    let outer = [(r, 0.0), (r, h)];
    let inner = [(r - t, 6.0 * MM), (r - t, h)];
    let (mut mesh, mut pieces) = hollow(&outer, &inner);
    // Handle: a half ring of tube radius 6 mm in the x-z plane whose ends sink into the wall.
    let (hr, tube, zc, cx) = (25.0 * MM, 6.0 * MM, h / 2.0, r - t / 2.0);
    let n = 13;
    let centre: Vec<Point> = (0..n)
        .map(|i| {
            let a = -PI / 2.0 + PI * i as f32 / (n - 1) as f32;
            Point::new(cx + hr * a.cos(), 0.0, zc + hr * a.sin())
        })
        .collect();
    let radii = vec![tube; n];
    let start_cap = Point::new(cx - 1.0 * MM, 0.0, zc - hr);
    let end_cap = Point::new(cx - 1.0 * MM, 0.0, zc + hr);
    let (handle, starts) = swept_tube(&centre, &radii, Vec3::y(), start_cap, end_cap, 12);
    let base = mesh.vertices.len() as u32;
    mesh.append(&handle);
    let ring_of = |j: usize| -> Vec<u32> { (0..12).map(|k| base + starts[j] + k).collect() };
    for j in (0..n - 1).step_by(2) {
        let mut p = ring_of(j);
        p.extend(ring_of((j + 2).min(n - 1)));
        if j == 0 {
            p.push(base);
        }
        pieces.push(points_of(&mesh, &p));
    }
    Shape { mesh, pieces: Some(pieces), physics: None }
}

/// Banana: a tapered tube about 190 mm long and 36 mm thick, curved in the x-y plane.
fn banana() -> Shape {
    let (arc_r, chord, thick) = (200.0 * MM, 170.0 * MM, 18.0 * MM);
    let span = 2.0 * (chord / 2.0 / arc_r).asin();
    let n = 17;
    let point_at = |s: f32| {
        let a = -span / 2.0 + span * s;
        // Arc centred on (0, -arc_r): the banana bows towards +y.
        Point::new(arc_r * a.sin(), arc_r * a.cos() - arc_r, 0.0)
    };
    let radii: Vec<f32> = (0..n)
        .map(|i| {
            let s = i as f32 / (n - 1) as f32;
            (thick * (PI * s).sin().powf(0.5)).max(4.0 * MM)
        })
        .collect();
    // Raise the thinner sections so every ring's bottom facet (at r·cos(π/16) below its centre,
    // see the half-segment offset of `swept_tube`) lies in one plane: the banana lies flat.
    let flat = (PI / 16.0).cos();
    let centre: Vec<Point> = (0..n)
        .map(|i| {
            let p = point_at(i as f32 / (n - 1) as f32);
            Point::new(p.x, p.y, (radii[i] - thick) * flat)
        })
        .collect();
    let tip = |a: Point, b: Point, len: f32| a + (a - b).normalize() * len;
    let start_cap = tip(centre[0], centre[1], 10.0 * MM);
    let end_cap = tip(centre[n - 1], centre[n - 2], 10.0 * MM);
    let (mesh, starts) = swept_tube(&centre, &radii, Vec3::z(), start_cap, end_cap, 16);
    let end_pole = mesh.vertices.len() as u32 - 1;
    let ring_of = |j: usize| -> Vec<u32> { (0..16).map(|k| starts[j] + k).collect() };
    let mut pieces = Vec::new();
    for j in (0..n - 1).step_by(2) {
        let mut p = ring_of(j);
        p.extend(ring_of((j + 2).min(n - 1)));
        if j == 0 {
            p.push(0);
        }
        if j + 2 >= n - 1 {
            p.push(end_pole);
        }
        pieces.push(points_of(&mesh, &p));
    }
    Shape { mesh, pieces: Some(pieces), physics: None }
}

/// The kind a numbered repeat's label names, the inverse of [`crate::sim::unique_labels`]' suffix:
/// `mug_2` -> `mug`; `None` for a label without a `_<digits>` suffix.
pub fn repeat_kind(label: &str) -> Option<&str> {
    label.rsplit_once('_').filter(|(_, n)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())).map(|(kind, _)| kind)
}

/// The names a segment label is looked up under, most specific first: the label itself,
/// then the kind of a numbered repeat ([`repeat_kind`]: `mug_2`, then `mug`). One rule for
/// every table keyed by catalogue name (size priors, a model's label slots).
pub fn label_lookups(label: &str) -> impl Iterator<Item = &str> {
    std::iter::once(label).chain(repeat_kind(label))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalog_has_at_least_15_closed_objects() {
        let cat = catalog();
        assert!(cat.len() >= 15);
        let mut names = std::collections::HashSet::new();
        for o in cat {
            assert!(names.insert(o.name), "duplicate {}", o.name);
            assert!(o.name.chars().all(|c| c.is_ascii_lowercase() || c == '_'));
            assert!(o.mesh.is_closed(), "{} not closed", o.name);
            assert!(o.volume > 0.0 && o.mass > 0.0, "{}", o.name);
            assert!(o.mesh.center_of_mass().coords.norm() < 1e-4, "{} not centred", o.name);
            assert!(!o.stable_poses.is_empty(), "{}", o.name);
            let sum: f32 = o.stable_poses.iter().map(|p| p.probability).sum();
            assert!((sum - 1.0).abs() < 1e-3, "{} poses sum {}", o.name, sum);
            assert!(!o.synonyms.is_empty() && !o.categories.is_empty());
        }
    }

    fn procedural(name: &str) -> &'static CatalogObject {
        lookup(name).unwrap()
    }

    fn scanned(label: &str) -> &'static CatalogObject {
        library()[library_index(&format!("scan:{label}")).unwrap()]
    }

    #[test]
    fn library_holds_the_catalogue_first_then_the_scans() {
        let lib = library();
        for (i, o) in catalog().iter().enumerate() {
            assert!(std::ptr::eq(lib[i], o), "catalogue index {i} is the library's");
            assert_eq!(o.source, ShapeSource::Procedural);
            let s = scanned(o.name);
            assert_eq!((s.name, s.source), (o.name, ShapeSource::Scan(scan::ScanGroup::Catalogue)), "each catalogue object has its scan");
        }
        let mut ids: Vec<&str> = lib.iter().map(|o| o.shape_id).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), lib.len(), "shape ids are unique");
        let leave_out = library_indices(ShapeSource::Scan(scan::ScanGroup::LeaveOut));
        assert!(leave_out.len() >= 5);
        for i in leave_out {
            assert!(lookup(lib[i].name).is_none(), "{} is a leave-out shape but the catalogue knows it", lib[i].name);
        }
        // Scans carry the real objects' masses (YCB): the cracker box is 411 g.
        assert!((scanned("cracker_box").mass - 0.411).abs() < 1e-6);
    }

    #[test]
    fn scans_keep_the_real_objects_size() {
        // Extents of the closed scans against the YCB set's own (mm, any axis order), within 3 mm.
        for (name, ycb) in [("cracker_box", [72.0, 164.0, 213.0]), ("master_chef_can", [102.0, 102.0, 140.0]), ("banana", [109.0, 178.0, 37.0])] {
            let (lo, hi) = scanned(name).mesh.bounds();
            let mut ext = [(hi.x - lo.x) * 1e3, (hi.y - lo.y) * 1e3, (hi.z - lo.z) * 1e3];
            let mut want = ycb;
            ext.sort_by(f32::total_cmp);
            want.sort_by(f32::total_cmp);
            for (e, w) in ext.iter().zip(want) {
                assert!((e - w).abs() < 3.0, "{name}: {ext:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn volumes_near_analytic() {
        let can = procedural("tomato_soup_can");
        let cyl = PI * 0.033f32.powi(2) * 0.101;
        assert!((can.volume / cyl - 1.0).abs() < 0.03, "{}", can.volume / cyl);
        let b = procedural("cracker_box");
        assert!((b.volume - 0.060 * 0.158 * 0.210).abs() < 1e-7);
        let orange = procedural("orange");
        let sphere = 4.0 / 3.0 * PI * 0.0365f32.powi(3);
        assert!((orange.volume / sphere - 1.0).abs() < 0.04, "{}", orange.volume / sphere);
        // Masses in the range of the real objects (kg).
        assert!((0.3..0.45).contains(&can.mass), "{}", can.mass);
        assert!((0.3..0.5).contains(&b.mass), "{}", b.mass);
    }

    #[test]
    fn concave_objects_have_compound_colliders() {
        for name in ["bowl", "mug", "banana"] {
            let o = lookup(name).unwrap();
            assert!(!o.convex);
            let c = o.collider.as_compound().expect("compound");
            assert!(c.shapes().len() > 3);
        }
        // The bowl's collider leaves its cavity free: a point 2 cm above the inner bottom is
        // outside every piece.
        let bowl = lookup("bowl").unwrap();
        let (lo, _) = bowl.mesh.bounds();
        let p = Vector::new(0.0, 0.0, lo.z + 0.027);
        assert!(!bowl.collider.contains_point(&Pose::identity(), p));
        assert!(lookup("mustard_bottle").unwrap().convex);
    }

    #[test]
    fn lookup_finds_names_only() {
        assert!(lookup("mustard_bottle").is_some());
        assert!(lookup("mustard").is_none());
        assert_eq!(lookup("mustard_bottle").unwrap().synonyms, &["mustard", "bottle"]);
    }
}
