//! The shelf as the physics checks see it: boards (support surfaces), walls, and axis-aligned
//! cuboid colliders, all estimated from the environment points.
//!
//! **Boards.** A horizontal surface fills an *area* within a thin height band, a vertical one
//! only a *line*. So the env points are binned by height ([`LAYER_BIN_M`]) and each bin's
//! coverage is the number of distinct [`COVER_CELL_M`] xy cells it touches: bins with at least
//! [`LAYER_PEAK_FRACTION`] of the best bin's coverage (and [`MIN_LAYER_CELLS`]) are horizontal
//! layers. Adjacent layers closer than [`MAX_BOARD_THICKNESS_M`] are one board (a top seen from
//! above and an underside seen from below). A face's height is the median of its points
//! (robust to depth noise). Whether it is a top or an underside follows from the camera height
//! (or, without a camera, from which side of it the board's front edge lies); the front edge —
//! a vertical strip at the board's front x — spans the thickness, and a board whose edge is
//! not seen gets [`DEFAULT_BOARD_THICKNESS_M`].
//!
//! Boards seen edge-on (the camera level with them) show only their front edge: a horizontal
//! strip of points at the boards' front x across the width, added as a board when no known
//! board explains it. Board rectangles are extended to the walls they nearly reach.
//!
//! **Walls.** Near each extreme of the env bounds (back: max x; left: max y; right: min y) the
//! points are binned along the wall's normal; a wall is a bin whose coverage in the other two
//! coordinates is large ([`WALL_MIN_CELLS`]) and which spans most of the shelf's height.
//!
//! **Colliders.** One cuboid per board slab (the lowest extended [`COLLIDER_PAD_M`] down as a
//! floor) and one per wall, extended outward by [`COLLIDER_PAD_M`] so nothing passes through.

use super::error::PerceptionError;
use crate::geometry::{Aabb, Board, Point, Vec3};
use parry3d::shape::Cuboid;
use std::collections::{BTreeMap, HashSet};

/// Height bin (m) of the horizontal-layer histogram (2 mm depth noise keeps a face in 1-2 bins).
pub const LAYER_BIN_M: f32 = 0.01;
/// Cell (m) for area coverage (y for layers, both in-plane axes for walls).
pub const COVER_CELL_M: f32 = 0.04;
/// Cell depth (m) along x for layer coverage: the camera looks along x, so a board seen at a
/// grazing angle has pixel rows several cm apart in x but dense points along y.
pub const COVER_CELL_X_M: f32 = 0.1;
/// Fewest interior cells for a horizontal layer (10 cells = 400 cm²).
pub const MIN_LAYER_CELLS: usize = 10;
/// A layer bin needs this fraction of the best bin's coverage (walls have none, so this only
/// guards against stray points).
pub const LAYER_PEAK_FRACTION: f32 = 0.05;
/// Layers closer than this (m) belong to the same board; also the front-edge search range.
pub const MAX_BOARD_THICKNESS_M: f32 = 0.05;
/// Assumed thickness (m) of a board seen as a single surface.
pub const DEFAULT_BOARD_THICKNESS_M: f32 = 0.018;
/// Width of the 10th-90th percentile range of a unit normal (`2 × 1.2816`).
pub const NORMAL_P10_P90_WIDTH: f32 = 2.5631;
/// 95th percentile of a unit normal.
pub const NORMAL_P95_Z: f32 = 1.6449;
/// Below this slab thickness (m) a board counts as seen from one side only.
pub const MIN_BOARD_THICKNESS_M: f32 = 0.005;
/// A layer whose interior heights spread (10th to 90th percentile) more than this (m) is a
/// slab seen through its thickness, not one face (2 mm depth noise spreads a face ~5 mm).
pub const VOLUME_SPREAD_M: f32 = 0.008;
/// Front-edge points this far (m) below/above a face tell a top from an underside.
pub const EDGE_OFFSET_M: f32 = 0.004;
/// Fewest front-edge points used to measure a board's thickness.
pub const EDGE_MIN_POINTS: usize = 5;
/// Depth (m) behind a board's front x searched for its front-edge points.
pub const FRONT_EDGE_DEPTH_M: f32 = 0.015;
/// Lateral inset (m) from the board's sides when reading its front edge (skips side walls).
pub const FRONT_EDGE_INSET_M: f32 = 0.05;
/// Free height (m) given to the topmost board (nothing above it).
pub const OPEN_TOP_CLEARANCE_M: f32 = 1.0;
/// Lower/upper fraction of points ignored when reading extents (outlier guard).
pub const EDGE_PERCENTILE: f32 = 0.005;
/// Slack (m) of the shared board thickness (`share_thickness_below`).
pub const SHARED_THICKNESS_SLACK_M: f32 = 0.001;
/// Largest raise (m) of a board seen from below by the shared thickness: further off, the
/// underside or the boards seen from above are wrong, not the top.
pub const SHARED_THICKNESS_MAX_RAISE_M: f32 = 0.012;
/// Walls are searched within this distance (m) of the env bounds' extremes.
pub const WALL_BAND_M: f32 = 0.06;
/// Bin (m) along a wall's normal.
pub const WALL_BIN_M: f32 = 0.01;
/// Fewest interior cells (in the wall's plane) for a wall (15 cells = 240 cm²).
pub const WALL_MIN_CELLS: usize = 15;
/// A wall spans at least this fraction of the env's height.
pub const WALL_MIN_HEIGHT_FRACTION: f32 = 0.5;
/// A board's far edge or side is moved onto a wall within this distance (m).
pub const WALL_REACH_M: f32 = 0.08;
/// A front-edge strip must cover this fraction of the boards' width.
pub const EDGE_STRIP_COVERAGE: f32 = 0.6;
/// Typical spacing (m) of the camera's pixel rows on a board's front edge (~0.35° at 1.5 m).
pub const EDGE_ROW_SPACING_M: f32 = 0.008;
/// Thinnest board (m) assumed when only its front edge was seen from below.
pub const MIN_EDGE_THICKNESS_M: f32 = 0.015;
/// Height bin (m) of the front-edge strip search.
pub const EDGE_STRIP_BIN_M: f32 = 0.005;
/// Outward depth (m) of wall and floor colliders.
pub const COLLIDER_PAD_M: f32 = 0.1;
/// A highest horizontal slab is the shelf's top panel (roof), not a board, when every side
/// wall ends within this distance (m) of its top; above a real top board the walls rise on.
pub const ROOF_WALL_MARGIN_M: f32 = 0.03;
/// Points closer than this (m) behind a board's estimated front plane do not bound its top
/// ([`EnvModel::ray_top_bound`]): front-face points pushed back by depth noise (and a front
/// estimated a few mm too far forward) can lie more than 1 cm behind the plane, where they
/// would bound the top up to 13 mm too low; 2.5 cm leaves them out.
pub const RAY_BEHIND_FRONT_M: f32 = 0.025;
/// Points, or rays crossing the front plane, less than this (m) above a board's bottom are
/// under the board and do not bound its top.
pub const RAY_ABOVE_BOTTOM_M: f32 = 0.001;

/// Which wall of the shelf.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum WallSide {
    /// Far side (max x).
    Back,
    /// Robot's left (max y).
    Left,
    /// Robot's right (min y).
    Right,
}

/// A vertical wall: the coordinate of its inner face and the box of its points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    /// Which wall.
    pub side: WallSide,
    /// Inner face: x for the back wall, y for the side walls.
    pub inner: f32,
    /// Bounds of the wall's points.
    pub bounds: Aabb,
}

/// What a shelf collider stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum ColliderKind {
    /// The slab of board `i` (index into [`EnvModel::boards`]).
    Board(usize),
    /// A wall.
    Wall(WallSide),
    /// The shelf's top panel (not a board: nothing is planned onto it).
    Roof,
}

/// An axis-aligned cuboid collider of the shelf.
#[derive(Clone, Debug, PartialEq)]
pub struct ShelfCollider {
    /// What it models.
    pub kind: ColliderKind,
    /// Centre (world frame).
    pub center: Point,
    /// Half edge lengths.
    pub half_extents: Vec3,
    /// The parry shape (centred at the origin; place it at `center`).
    pub shape: Cuboid,
}

impl ShelfCollider {
    fn new(kind: ColliderKind, min: Point, max: Point) -> ShelfCollider {
        let center = nalgebra::center(&min, &max);
        let he = ((max - min) * 0.5).map(|v| v.max(1e-3));
        ShelfCollider { kind, center, half_extents: he, shape: Cuboid::new(parry3d::math::Vector::new(he.x, he.y, he.z)) }
    }

    /// World bounds of the cuboid.
    pub fn bounds(&self) -> Aabb {
        Aabb { min: self.center - self.half_extents, max: self.center + self.half_extents }
    }
}

/// The shelf model used by the checks.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvModel {
    /// Support surfaces, ascending by height.
    pub boards: Vec<Board>,
    /// Bottom (underside) height of each board's slab, same order.
    pub board_bottoms: Vec<f32>,
    /// Whether each board's height is uncertain: inferred from its front edge only or from
    /// objects standing on it, rather than seen as a surface.
    pub inferred: Vec<bool>,
    /// Detected walls.
    pub walls: Vec<Wall>,
    /// Collision geometry (board slabs, walls).
    pub colliders: Vec<ShelfCollider>,
    /// Bounds of all env points.
    pub bounds: Aabb,
    /// The top panel's slab `(top face, bottom z)`, when the highest slab is a roof (see
    /// [`ROOF_WALL_MARGIN_M`]): a collider, but not in `boards`, so nothing is placed on it and
    /// "the top shelf" means the highest board inside.
    pub roof: Option<(Board, f32)>,
}

/// Value at fraction `q` of a sorted copy of `v` (nearest rank).
fn percentile(v: &mut [f32], q: f32) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() - 1) as f32 * q.clamp(0.0, 1.0)).round() as usize;
    v[i.min(v.len() - 1)]
}

/// Raises the top of every board seen from below (its top above `camera_z`) to its underside
/// plus the thickest board seen from above, less [`SHARED_THICKNESS_SLACK_M`], when that is at
/// most [`SHARED_THICKNESS_MAX_RAISE_M`] higher: the boards of one shelf are cut from one
/// sheet, and from above a board shows its top and its front edge's full height, while from
/// below only the underside is certain and the top comes from the front edge's highest rows,
/// which the view can miss. The shared thickness corrects tops of boards seen from below that
/// are estimated up to about 1 cm low (`tools/board_tops.rs` compares the tops with the truth).
fn share_thickness_below(slabs: &mut [(Board, f32)], camera_z: f32) {
    let thickness = slabs.iter().filter(|(b, _)| camera_z > b.top_z).map(|(b, bottom)| b.top_z - bottom).fold(f32::NEG_INFINITY, f32::max);
    if !thickness.is_finite() {
        return;
    }
    for (b, bottom) in slabs.iter_mut().filter(|(b, _)| camera_z < b.top_z) {
        let top = *bottom + thickness - SHARED_THICKNESS_SLACK_M;
        if top > b.top_z && top - b.top_z <= SHARED_THICKNESS_MAX_RAISE_M {
            b.top_z = top;
        }
    }
}

/// Cell index of a coordinate.
fn cell(v: f32, size: f32) -> i64 {
    (v / size).floor() as i64
}

impl EnvModel {
    /// The boards' top heights (world z), in board order: what the pose network is given as
    /// its board tops ([`crate::model::PreparedScene::with_perception`]).
    pub fn board_tops(&self) -> Vec<f32> {
        self.boards.iter().map(|b| b.top_z).collect()
    }

    /// Estimates boards, walls and colliders from the environment points (module docs),
    /// without knowing the viewpoint: a board seen as a single surface is taken as a top.
    pub fn from_points(points: &[Point]) -> Result<EnvModel, PerceptionError> {
        EnvModel::from_points_seen_from(points, None)
    }

    /// As [`EnvModel::from_points`], knowing the camera: a board seen as a single surface
    /// above the camera is its underside, so its top is [`DEFAULT_BOARD_THICKNESS_M`] higher.
    pub fn from_points_seen_from(points: &[Point], camera: Option<&Point>) -> Result<EnvModel, PerceptionError> {
        let pts: Vec<Point> = points.iter().copied().filter(|p| p.coords.iter().all(|x| x.is_finite())).collect();
        let bounds = Aabb::from_points(&pts).ok_or(PerceptionError::EmptyEnvironment)?;
        let layers = horizontal_layers(&pts);
        // Merge layers into boards: (z_lo, z_hi, member points, interior-cell heights).
        let mut groups: Vec<Layer> = Vec::new();
        for l in layers {
            match groups.last_mut() {
                Some(g) if l.z_lo - g.z_hi <= MAX_BOARD_THICKNESS_M => {
                    g.z_hi = g.z_hi.max(l.z_hi);
                    g.members.extend(l.members);
                    g.heights.extend(l.heights);
                }
                _ => groups.push(l),
            }
        }
        if groups.is_empty() {
            return Err(PerceptionError::NoBoards { points: pts.len() });
        }
        let mut slabs: Vec<(Board, f32)> = Vec::new();
        for g in &mut groups {
            let mut xs: Vec<f32> = g.members.iter().map(|&i| pts[i].x).collect();
            let mut ys: Vec<f32> = g.members.iter().map(|&i| pts[i].y).collect();
            let x0 = percentile(&mut xs, EDGE_PERCENTILE);
            let x1 = percentile(&mut xs, 1.0 - EDGE_PERCENTILE);
            let y0 = percentile(&mut ys, EDGE_PERCENTILE);
            let y1 = percentile(&mut ys, 1.0 - EDGE_PERCENTILE);
            let h = &mut g.heights;
            let (p02, p10, p50, p90, p98) = (percentile(h, 0.02), percentile(h, 0.1), percentile(h, 0.5), percentile(h, 0.9), percentile(h, 0.98));
            // Front edge: a vertical strip at the board's front x spanning its thickness.
            let inset = FRONT_EDGE_INSET_M.min(0.25 * (y1 - y0));
            let edge: Vec<f32> = pts
                .iter()
                .filter(|p| {
                    p.x >= x0 - LAYER_BIN_M
                        && p.x <= x0 + FRONT_EDGE_DEPTH_M
                        && p.y >= y0 + inset
                        && p.y <= y1 - inset
                        && (p.z - p50).abs() <= MAX_BOARD_THICKNESS_M
                })
                .map(|p| p.z)
                .collect();
            let mut below: Vec<f32> = edge.iter().copied().filter(|z| *z < p50 - EDGE_OFFSET_M).collect();
            let mut above: Vec<f32> = edge.iter().copied().filter(|z| *z > p50 + EDGE_OFFSET_M).collect();
            let (bottom, top) = if p90 - p10 > VOLUME_SPREAD_M {
                // Points through the slab's thickness (or both faces seen).
                (p02, p98)
            } else {
                // One face seen, at the median height: a top seen from above (its front edge
                // hangs below it) or an underside seen from below (its edge rises above it).
                let from_above = match camera {
                    Some(c) => c.z > p50,
                    None => below.len() >= above.len(),
                };
                if from_above {
                    let b = if below.len() >= EDGE_MIN_POINTS { percentile(&mut below, 0.05) } else { p50 - DEFAULT_BOARD_THICKNESS_M };
                    (b.min(p50 - MIN_BOARD_THICKNESS_M), p50)
                } else {
                    // The edge's top row lies between 0 and a row spacing below the true top
                    // (half a spacing on average); its 95th percentile also sits 1.645 σ of
                    // depth noise above that row, σ read off the seen face's own height
                    // spread (p90 - p10 = 2.563 σ).
                    let sigma = (p90 - p10) / NORMAL_P10_P90_WIDTH;
                    let t = if above.len() >= EDGE_MIN_POINTS {
                        percentile(&mut above, 0.95) - NORMAL_P95_Z * sigma + 0.5 * EDGE_ROW_SPACING_M
                    } else {
                        p50 + DEFAULT_BOARD_THICKNESS_M
                    };
                    (p50, t.max(p50 + MIN_EDGE_THICKNESS_M))
                }
            };
            slabs.push((Board { top_z: top, min_xy: [x0, y0], max_xy: [x1, y1], clearance: OPEN_TOP_CLEARANCE_M }, bottom));
        }
        // The boards of one shelf share their front and back edges: the far part of a board
        // is often hidden (behind objects, or beyond a grazing view), so each board gets the
        // median front and the deepest back seen on any board.
        let mut x0s: Vec<f32> = slabs.iter().map(|(b, _)| b.min_xy[0]).collect();
        let front = percentile(&mut x0s, 0.5);
        let back = slabs.iter().map(|(b, _)| b.max_xy[0]).fold(f32::NEG_INFINITY, f32::max);
        for (b, _) in &mut slabs {
            b.min_xy[0] = front;
            b.max_xy[0] = back;
        }
        if let Some(c) = camera {
            share_thickness_below(&mut slabs, c.z);
        }
        let seen = slabs.len();
        let edge_only = edge_only_boards(&pts, &mut slabs, camera);
        let walls: Vec<Wall> = [WallSide::Back, WallSide::Left, WallSide::Right].into_iter().filter_map(|s| find_wall(&pts, &bounds, s)).collect();
        // Boards reach the walls (their far part is often hidden behind objects).
        for (b, _) in &mut slabs {
            for w in &walls {
                match w.side {
                    WallSide::Back if w.inner > b.max_xy[0] && w.inner - b.max_xy[0] <= WALL_REACH_M => b.max_xy[0] = w.inner,
                    WallSide::Left if w.inner > b.max_xy[1] && w.inner - b.max_xy[1] <= WALL_REACH_M => b.max_xy[1] = w.inner,
                    WallSide::Right if w.inner < b.min_xy[1] && b.min_xy[1] - w.inner <= WALL_REACH_M => b.min_xy[1] = w.inner,
                    _ => {}
                }
            }
        }
        let inferred: Vec<bool> = (0..seen + edge_only).map(|i| i >= seen).collect();
        Ok(EnvModel::assemble(slabs, inferred, walls, bounds))
    }

    /// Boards sorted by height, their clearances, and the colliders, from board slabs
    /// `(board, bottom_z)` and walls.
    fn assemble(slabs: Vec<(Board, f32)>, inferred: Vec<bool>, walls: Vec<Wall>, bounds: Aabb) -> EnvModel {
        let mut slabs: Vec<((Board, f32), bool)> = slabs.into_iter().zip(inferred).collect();
        slabs.sort_by(|a, b| a.0 .0.top_z.total_cmp(&b.0 .0.top_z));
        let (slabs, inferred): (Vec<(Board, f32)>, Vec<bool>) = slabs.into_iter().unzip();
        let mut inferred = inferred;
        let mut slabs = slabs;
        // Clearance: up to the underside of the next overlapping board above.
        for i in 0..slabs.len() {
            let b = slabs[i].0;
            let above = slabs[i + 1..]
                .iter()
                .filter(|(o, bot)| *bot > b.top_z && o.min_xy[0] < b.max_xy[0] && o.max_xy[0] > b.min_xy[0] && o.min_xy[1] < b.max_xy[1] && o.max_xy[1] > b.min_xy[1])
                .map(|(_, bot)| *bot)
                .fold(f32::INFINITY, f32::min);
            slabs[i].0.clearance = if above.is_finite() { above - b.top_z } else { OPEN_TOP_CLEARANCE_M };
        }
        let roof = if is_roof(&slabs, &walls) {
            inferred.pop();
            slabs.pop()
        } else {
            None
        };
        let mut colliders = Vec::new();
        if let Some((b, bottom)) = roof {
            colliders.push(ShelfCollider::new(ColliderKind::Roof, Point::new(b.min_xy[0], b.min_xy[1], bottom), Point::new(b.max_xy[0], b.max_xy[1], b.top_z)));
        }
        for (i, (b, bottom)) in slabs.iter().enumerate() {
            let z0 = if i == 0 { bottom.min(b.top_z - COLLIDER_PAD_M) } else { *bottom };
            colliders.push(ShelfCollider::new(
                ColliderKind::Board(i),
                Point::new(b.min_xy[0], b.min_xy[1], z0),
                Point::new(b.max_xy[0], b.max_xy[1], b.top_z),
            ));
        }
        for w in &walls {
            let (lo, hi) = (bounds.min, bounds.max);
            let (min, max) = match w.side {
                WallSide::Back => (
                    Point::new(w.inner, lo.y, lo.z),
                    Point::new(w.bounds.max.x.max(w.inner + COLLIDER_PAD_M), hi.y, hi.z),
                ),
                WallSide::Left => (
                    Point::new(lo.x, w.inner, lo.z),
                    Point::new(hi.x, w.bounds.max.y.max(w.inner + COLLIDER_PAD_M), hi.z),
                ),
                WallSide::Right => (
                    Point::new(lo.x, w.bounds.min.y.min(w.inner - COLLIDER_PAD_M), lo.z),
                    Point::new(hi.x, w.inner, hi.z),
                ),
            };
            colliders.push(ShelfCollider::new(ColliderKind::Wall(w.side), min, max));
        }
        EnvModel {
            boards: slabs.iter().map(|s| s.0).collect(),
            board_bottoms: slabs.iter().map(|s| s.1).collect(),
            inferred,
            walls,
            colliders,
            bounds,
            roof,
        }
    }

    /// The board slabs `(top face, bottom z)` with their inferred flags, roof included, as
    /// `assemble` takes them.
    fn slabs_with_roof(&self) -> (Vec<(Board, f32)>, Vec<bool>) {
        let mut slabs: Vec<(Board, f32)> = self.boards.iter().copied().zip(self.board_bottoms.iter().copied()).collect();
        let mut inferred = self.inferred.clone();
        if let Some(r) = self.roof {
            slabs.push(r);
            inferred.push(false);
        }
        (slabs, inferred)
    }

    /// Moves board `i`'s top (and slab) to `top_z`, e.g. onto the bottoms of the objects seen
    /// standing on it; boards stay sorted, so indices may change.
    pub fn set_board_top(&mut self, i: usize, top_z: f32) {
        let (mut slabs, inferred) = self.slabs_with_roof();
        if i >= self.boards.len() {
            return;
        }
        let Some(s) = slabs.get_mut(i) else { return };
        let dz = top_z - s.0.top_z;
        s.0.top_z = top_z;
        s.1 += dz;
        *self = EnvModel::assemble(slabs, inferred, self.walls.clone(), self.bounds);
    }

    /// Raises every board's top (and slab) by `dz`, the roof excepted: [`Self::set_board_top`]
    /// for all boards at once, with a single reassembly.
    pub fn raise_boards(&mut self, dz: f32) {
        let (mut slabs, inferred) = self.slabs_with_roof();
        for s in slabs.iter_mut().take(self.boards.len()) {
            let top = s.0.top_z + dz;
            s.1 += top - s.0.top_z;
            s.0.top_z = top;
        }
        *self = EnvModel::assemble(slabs, inferred, self.walls.clone(), self.bounds);
    }

    /// Adds a board that was not seen (e.g. viewed edge-on) but that an object stands on:
    /// top at `top_z`, the xy rectangle of the seen board nearest in height,
    /// [`DEFAULT_BOARD_THICKNESS_M`] thick. Board indices may change (boards stay sorted).
    pub fn add_inferred_board(&mut self, top_z: f32) {
        let Some(like) = self.boards.iter().min_by(|a, b| (a.top_z - top_z).abs().total_cmp(&(b.top_z - top_z).abs())).copied() else {
            return;
        };
        let board = Board { top_z, clearance: OPEN_TOP_CLEARANCE_M, ..like };
        let (mut slabs, mut inferred) = self.slabs_with_roof();
        slabs.push((board, top_z - DEFAULT_BOARD_THICKNESS_M));
        inferred.push(true);
        *self = EnvModel::assemble(slabs, inferred, self.walls.clone(), self.bounds);
    }

    /// The shelf's free space: in front of the back wall's inner face and between the side
    /// walls' (unbounded where a wall was not seen, and in z). Objects at rest lie inside it.
    pub fn interior(&self) -> Aabb {
        let inf = f32::INFINITY;
        let mut free = Aabb { min: Point::new(-inf, -inf, -inf), max: Point::new(inf, inf, inf) };
        for w in &self.walls {
            match w.side {
                WallSide::Back => free.max.x = free.max.x.min(w.inner),
                WallSide::Left => free.max.y = free.max.y.min(w.inner),
                WallSide::Right => free.min.y = free.min.y.max(w.inner),
            }
        }
        free
    }

    /// An upper bound on board `i`'s top from the rays of the camera at `camera` to `points`
    /// seen behind the board's front face.
    ///
    /// A point `p` behind the front plane `x = x_f` is only visible if its ray passes over the
    /// board's front top edge (or under its bottom): the ray's height where it crosses the
    /// front plane, `h = c_z + (p_z - c_z) (x_f - c_x) / (p_x - c_x)`, is at least the top
    /// whenever it is above the board's bottom. Depth noise moves a point along its own ray,
    /// so `h` is free of it. When the camera is level with or below the top, the lowest such
    /// ray grazes the edge, so the bound is tight to about one pixel pitch. `None` when no ray
    /// qualifies or the camera is not in front of the board.
    pub fn ray_top_bound(&self, i: usize, points: &[Point], camera: &Point) -> Option<f32> {
        let b = self.boards.get(i)?;
        let bottom = *self.board_bottoms.get(i)?;
        let x_f = b.min_xy[0];
        if camera.x >= x_f {
            return None;
        }
        let (y0, y1) = (b.min_xy[1] + FRONT_EDGE_INSET_M, b.max_xy[1] - FRONT_EDGE_INSET_M);
        points
            .iter()
            .filter(|p| p.x >= x_f + RAY_BEHIND_FRONT_M && p.z > bottom + RAY_ABOVE_BOTTOM_M && p.coords.iter().all(|v| v.is_finite()))
            .filter_map(|p| {
                let f = (x_f - camera.x) / (p.x - camera.x);
                let h = camera.z + (p.z - camera.z) * f;
                let y = camera.y + (p.y - camera.y) * f;
                (y >= y0 && y <= y1 && h > bottom + RAY_ABOVE_BOTTOM_M).then_some(h)
            })
            .min_by(f32::total_cmp)
    }

    /// The highest board whose rectangle contains `(x, y)` (shrunk by `margin`) and whose top
    /// is at most `z + tol`.
    pub fn board_under(&self, x: f32, y: f32, z: f32, tol: f32, margin: f32) -> Option<usize> {
        self.boards
            .iter()
            .enumerate()
            .filter(|(_, b)| b.top_z <= z + tol && b.contains_xy(x, y, margin))
            .max_by(|a, b| a.1.top_z.total_cmp(&b.1.top_z))
            .map(|(i, _)| i)
    }
}

/// Boards seen edge-on (the camera level with them) leave no horizontal layer, but their front
/// edge is a horizontal strip of points at the boards' front x spanning the shelf's width.
/// Strips not explained by a known board are added as boards (top = the strip's top; the
/// thickness of the strip, or [`DEFAULT_BOARD_THICKNESS_M`] when only one row was seen).
fn edge_only_boards(pts: &[Point], slabs: &mut Vec<(Board, f32)>, camera: Option<&Point>) -> usize {
    let Some((like, _)) = slabs.first().copied() else { return 0 };
    let before = slabs.len();
    let mut x0s: Vec<f32> = slabs.iter().map(|(b, _)| b.min_xy[0]).collect();
    let x_front = percentile(&mut x0s, 0.5);
    let (y0, y1) = slabs.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |a, (b, _)| (a.0.min(b.min_xy[1]), a.1.max(b.max_xy[1])));
    let inset = FRONT_EDGE_INSET_M.min(0.25 * (y1 - y0));
    let (ya, yb) = (y0 + inset, y1 - inset);
    let strip: Vec<&Point> = pts.iter().filter(|p| p.x >= x_front - 2.0 * LAYER_BIN_M && p.x <= x_front + FRONT_EDGE_DEPTH_M && p.y >= ya && p.y <= yb).collect();
    let mut keys: Vec<(i64, i64)> = strip.iter().map(|p| (cell(p.z, EDGE_STRIP_BIN_M), cell(p.y, COVER_CELL_M / 2.0))).collect();
    keys.sort_unstable();
    keys.dedup();
    let mut cov: BTreeMap<i64, usize> = BTreeMap::new();
    for k in &keys {
        *cov.entry(k.0).or_default() += 1;
    }
    let need = (EDGE_STRIP_COVERAGE * (yb - ya) / (COVER_CELL_M / 2.0)).ceil() as usize;
    let mut runs: Vec<(i64, i64)> = Vec::new();
    for (&b, &c) in &cov {
        if c < need.max(1) {
            continue;
        }
        match runs.last_mut() {
            Some(r) if b - r.1 <= 2 => r.1 = b,
            _ => runs.push((b, b)),
        }
    }
    for (lo_bin, hi_bin) in runs {
        let mut zs: Vec<f32> = strip.iter().map(|p| p.z).filter(|z| cell(*z, EDGE_STRIP_BIN_M) >= lo_bin && cell(*z, EDGE_STRIP_BIN_M) <= hi_bin).collect();
        if zs.is_empty() {
            continue;
        }
        let (lo, hi) = (percentile(&mut zs, 0.02), percentile(&mut zs, 0.98));
        if hi - lo > MAX_BOARD_THICKNESS_M {
            continue;
        }
        // The camera's pixel rows cross the edge at discrete heights, so the true top lies up
        // to a row spacing above the highest row: 3/4 of a typical spacing is added (a board
        // placed a few mm high only makes objects drop a little; one placed low sinks them).
        // Seen from below, the lowest row is near the underside, and boards are at least
        // MIN_EDGE_THICKNESS_M thick.
        let mut hi = hi + 0.75 * EDGE_ROW_SPACING_M;
        if camera.is_some_and(|c| c.z < lo) {
            hi = hi.max(lo + MIN_EDGE_THICKNESS_M);
        }
        let known = slabs.iter().any(|(b, bottom)| lo <= b.top_z + MAX_BOARD_THICKNESS_M && hi >= bottom - MAX_BOARD_THICKNESS_M);
        if known {
            continue;
        }
        let bottom = if hi - lo >= MIN_BOARD_THICKNESS_M { lo } else { hi - DEFAULT_BOARD_THICKNESS_M };
        slabs.push((Board { top_z: hi, clearance: OPEN_TOP_CLEARANCE_M, ..like }, bottom));
    }
    slabs.len() - before
}

/// A horizontal layer (or a board's merged layers).
struct Layer {
    /// Lowest height of an interior-cell point.
    z_lo: f32,
    /// Highest height of an interior-cell point.
    z_hi: f32,
    /// Every point of the layer's bins (for the xy extents).
    members: Vec<usize>,
    /// Heights of the points in interior cells (walls cut by the bins excluded).
    heights: Vec<f32>,
}

/// Horizontal layers, ascending. Heights are read from the points in interior cells only (a
/// wall cut by the bin above a board's top would otherwise raise it); the member list holds
/// every point of the layer's bins.
fn horizontal_layers(pts: &[Point]) -> Vec<Layer> {
    let key = |p: &Point| (cell(p.z, LAYER_BIN_M), cell(p.x, COVER_CELL_X_M), cell(p.y, COVER_CELL_M));
    let interior = interior_coverage(pts.iter().map(key).collect());
    let best = interior.values().map(|c| c.len()).max().unwrap_or(0);
    let thr = MIN_LAYER_CELLS.max((LAYER_PEAK_FRACTION * best as f32).ceil() as usize);
    let bins: Vec<i64> = interior.iter().filter(|(_, c)| c.len() >= thr).map(|(&b, _)| b).collect();
    // Runs of qualifying bins (a one-bin gap is tolerated).
    let mut runs: Vec<(i64, i64)> = Vec::new();
    for b in bins {
        match runs.last_mut() {
            Some(r) if b - r.1 <= 2 => r.1 = b,
            _ => runs.push((b, b)),
        }
    }
    // A run taller than a board is not a horizontal surface.
    runs.retain(|r| ((r.1 - r.0 + 1) as f32) * LAYER_BIN_M <= MAX_BOARD_THICKNESS_M);
    let mut layers: Vec<Layer> = runs.iter().map(|_| Layer { z_lo: f32::INFINITY, z_hi: f32::NEG_INFINITY, members: Vec::new(), heights: Vec::new() }).collect();
    for (i, p) in pts.iter().enumerate() {
        let (b, cx, cy) = key(p);
        // runs are sorted and disjoint: binary search by start.
        let k = runs.partition_point(|r| r.0 <= b);
        if k > 0 && b <= runs[k - 1].1 {
            let l = &mut layers[k - 1];
            l.members.push(i);
            if interior.get(&b).is_some_and(|c| c.contains(&(cx, cy))) {
                l.z_lo = l.z_lo.min(p.z);
                l.z_hi = l.z_hi.max(p.z);
                l.heights.push(p.z);
            }
        }
    }
    layers.retain(|l| !l.heights.is_empty());
    layers
}

/// Per bin, the number of *interior* cells: occupied cells whose four in-plane neighbours are
/// occupied too. A surface seen face-on has many; a surface cut edge-on (a line of cells one
/// or two wide) has none, which is what separates boards from walls in a height bin.
fn interior_coverage(mut keys: Vec<(i64, i64, i64)>) -> BTreeMap<i64, HashSet<(i64, i64)>> {
    keys.sort_unstable();
    keys.dedup();
    let mut out = BTreeMap::new();
    let mut start = 0;
    while start < keys.len() {
        let bin = keys[start].0;
        let end = start + keys[start..].partition_point(|k| k.0 == bin);
        let cells: HashSet<(i64, i64)> = keys[start..end].iter().map(|k| (k.1, k.2)).collect();
        let interior: HashSet<(i64, i64)> = cells
            .iter()
            .copied()
            .filter(|&(a, b)| cells.contains(&(a - 1, b)) && cells.contains(&(a + 1, b)) && cells.contains(&(a, b - 1)) && cells.contains(&(a, b + 1)))
            .collect();
        out.insert(bin, interior);
        start = end;
    }
    out
}

/// The wall at one extreme of the env bounds, if the points there form one.
fn find_wall(pts: &[Point], bounds: &Aabb, side: WallSide) -> Option<Wall> {
    // (normal-axis coordinate, the two in-plane coordinates); `sign` +1 for max-side walls.
    let (axis, sign) = match side {
        WallSide::Back => (0usize, 1.0f32),
        WallSide::Left => (1, 1.0),
        WallSide::Right => (1, -1.0),
    };
    let extreme = if sign > 0.0 { bounds.max[axis] } else { bounds.min[axis] };
    let (a, b) = if axis == 0 { (1, 2) } else { (0, 2) };
    let band: Vec<&Point> = pts.iter().filter(|p| (extreme - p[axis]) * sign <= WALL_BAND_M).collect();
    let keys: Vec<(i64, i64, i64)> = band.iter().map(|p| (cell(p[axis], WALL_BIN_M), cell(p[a], COVER_CELL_M), cell(p[b], COVER_CELL_M))).collect();
    let coverage: BTreeMap<i64, usize> = interior_coverage(keys).into_iter().map(|(k, c)| (k, c.len())).collect();
    let best = coverage.values().copied().max().unwrap_or(0);
    if best < WALL_MIN_CELLS {
        return None;
    }
    let bins: Vec<i64> = coverage.iter().filter(|(_, &c)| 2 * c >= best).map(|(&k, _)| k).collect();
    let wall_pts: Vec<Point> = band.iter().filter(|p| bins.binary_search(&cell(p[axis], WALL_BIN_M)).is_ok()).map(|p| **p).collect();
    let wb = Aabb::from_points(&wall_pts)?;
    let height = bounds.max.z - bounds.min.z;
    if wb.max.z - wb.min.z < WALL_MIN_HEIGHT_FRACTION * height {
        return None;
    }
    let mut coord: Vec<f32> = wall_pts.iter().map(|p| p[axis]).collect();
    let inner = if sign > 0.0 { percentile(&mut coord, 0.02) } else { percentile(&mut coord, 0.98) };
    Some(Wall { side, inner, bounds: wb })
}

/// Whether the highest of the sorted `slabs` is the shelf's top panel: there is a board below
/// it, side walls were found, and every side wall ends within [`ROOF_WALL_MARGIN_M`] of its top.
fn is_roof(slabs: &[(Board, f32)], walls: &[Wall]) -> bool {
    let Some((top, _)) = slabs.last() else { return false };
    let sides: Vec<&Wall> = walls.iter().filter(|w| matches!(w.side, WallSide::Left | WallSide::Right)).collect();
    slabs.len() >= 2 && !sides.is_empty() && sides.iter().all(|w| w.bounds.max.z <= top.top_z + ROOF_WALL_MARGIN_M)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A synthetic shelf: 3 boards (2 cm slabs, dense points through their volume) at tops
    /// 0.02, 0.42, 0.82 m, x in [0.4, 0.8], y in [-0.4, 0.4]; back wall at x 0.8..0.82 and
    /// side walls at |y| 0.4..0.42, up to 1.0 m.
    pub(crate) fn synthetic_shelf() -> Vec<Point> {
        let mut pts = Vec::new();
        let step = 0.01;
        let range = |a: f32, b: f32| {
            let n = ((b - a) / step).round() as usize;
            (0..=n).map(move |i| a + (b - a) * i as f32 / n as f32)
        };
        for top in [0.02f32, 0.42, 0.82] {
            for x in range(0.4, 0.8) {
                for y in range(-0.4, 0.4) {
                    for z in [top - 0.02, top - 0.01, top] {
                        pts.push(Point::new(x, y, z));
                    }
                }
            }
        }
        for z in range(0.0, 1.0) {
            for y in range(-0.42, 0.42) {
                for x in [0.80, 0.81, 0.82] {
                    pts.push(Point::new(x, y, z));
                }
            }
            for x in range(0.4, 0.82) {
                for y in [0.40, 0.41, 0.42] {
                    pts.push(Point::new(x, y, z));
                    pts.push(Point::new(x, -y, z));
                }
            }
        }
        pts
    }

    #[test]
    fn boards_and_walls_of_a_synthetic_shelf() {
        let env = EnvModel::from_points(&synthetic_shelf()).unwrap();
        let tops: Vec<f32> = env.boards.iter().map(|b| b.top_z).collect();
        assert_eq!(tops.len(), 3, "boards {:?}", env.boards);
        for (t, want) in tops.iter().zip([0.02, 0.42, 0.82]) {
            assert!((t - want).abs() < 0.004, "top {t} want {want}");
        }
        assert!((env.boards[0].clearance - 0.38).abs() < 0.01, "clearance {}", env.boards[0].clearance);
        assert!((env.boards[1].min_xy[0] - 0.4).abs() < 0.02);
        let sides: Vec<WallSide> = env.walls.iter().map(|w| w.side).collect();
        assert_eq!(sides, vec![WallSide::Back, WallSide::Left, WallSide::Right]);
        assert!((env.walls[0].inner - 0.80).abs() < 0.011, "back {}", env.walls[0].inner);
        assert!((env.walls[1].inner - 0.40).abs() < 0.011, "left {}", env.walls[1].inner);
        assert!((env.walls[2].inner + 0.40).abs() < 0.011, "right {}", env.walls[2].inner);
        assert_eq!(env.colliders.len(), 6);
        let free = env.interior();
        assert_eq!((free.max.x, free.max.y, free.min.y), (env.walls[0].inner, env.walls[1].inner, env.walls[2].inner));
        assert!(free.min.x.is_infinite() && free.min.z.is_infinite() && free.max.z.is_infinite());
    }

    #[test]
    fn boards_seen_from_below_share_the_thickness_of_those_seen_from_above() {
        // Camera at 0.75 m: boards 0 and 1 are seen from above (25 and 27 mm thick), board 2
        // from below with its top 6.9 mm low, board 3 from below 20 mm low (beyond the cap).
        let board = |top: f32| Board { top_z: top, min_xy: [0.5, -0.5], max_xy: [0.9, 0.5], clearance: 0.3 };
        let mut slabs = vec![(board(0.30), 0.275), (board(0.60), 0.573), (board(0.9931 - 0.0069), 0.9661), (board(1.25), 1.243)];
        share_thickness_below(&mut slabs, 0.75);
        assert_eq!((slabs[0].0.top_z, slabs[1].0.top_z), (0.30, 0.60), "boards seen from above keep their tops");
        assert!((slabs[2].0.top_z - (0.9661 + 0.027 - SHARED_THICKNESS_SLACK_M)).abs() < 1e-6, "{}", slabs[2].0.top_z);
        assert_eq!(slabs[3].0.top_z, 1.25, "a raise beyond the cap is not trusted");
        // Without a board seen from above there is nothing to share.
        let mut below = vec![(board(0.9862), 0.9661)];
        share_thickness_below(&mut below, 0.5);
        assert_eq!(below[0].0.top_z, 0.9862);
    }

    #[test]
    fn ray_top_bound_is_the_lowest_ray_over_the_front_edge() {
        let env = EnvModel::from_points(&synthetic_shelf()).unwrap();
        let (top, bottom, x_f) = (env.boards[1].top_z, env.board_bottoms[1], env.boards[1].min_xy[0]);
        let cam = Point::new(-0.5, 0.05, top - 0.01);
        // Points on the back wall (x = 0.8) along rays crossing the front plane at heights h;
        // each is pushed a little along its own ray (depth noise), which must not matter.
        let at = |h: f32, y: f32, noise: f32| {
            let q = Point::new(x_f, y, h);
            let d = (q - cam).normalize();
            let t = (0.8 - cam.x) / d.x + noise;
            cam + d * t
        };
        let over = [top + 0.0025, top + 0.006, top + 0.02];
        let mut pts: Vec<Point> = over.iter().enumerate().map(|(k, &h)| at(h, -0.1 + 0.1 * k as f32, 0.003 * (k as f32 - 1.0))).collect();
        // Under the board (reaching the board below), beside it (beyond the side inset) and on
        // the front face itself: none bounds the top.
        pts.push(at(bottom - 0.005, 0.0, 0.0));
        pts.push(at(top - 0.01, 0.399, 0.0));
        pts.push(Point::new(x_f + 0.002, 0.0, top - 0.005));
        pts.push(Point::new(x_f + 0.015, 0.0, top - 0.005));
        let bound = env.ray_top_bound(1, &pts, &cam).unwrap();
        assert!((bound - (top + 0.0025)).abs() < 1e-4, "bound {bound}, top {top}");
        assert!(bound >= top);
        // A camera behind the front, or no qualifying ray: no bound.
        assert_eq!(env.ray_top_bound(1, &pts, &Point::new(0.5, 0.0, top)), None);
        assert_eq!(env.ray_top_bound(1, &pts[3..], &cam), None);
        assert_eq!(env.ray_top_bound(9, &pts, &cam), None);
    }

    #[test]
    fn empty_or_flat_walls_only_env_is_an_error() {
        assert_eq!(EnvModel::from_points(&[]), Err(PerceptionError::EmptyEnvironment));
        let wall: Vec<Point> = (0..100).flat_map(|i| (0..100).map(move |j| Point::new(1.0, i as f32 * 0.01, j as f32 * 0.01))).collect();
        assert!(matches!(EnvModel::from_points(&wall), Err(PerceptionError::NoBoards { .. })));
    }
}
