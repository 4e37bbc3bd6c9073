//! Fuzz target: arbitrary bytes through the scene PLY reader (`scene::read_ply_bytes`, the
//! function `read_ply` and so `rearrange inspect/plan --scene` call after reading the file).
//!
//! Properties checked:
//! - the reader returns `Ok` or a typed `SceneError` and never panics or hangs;
//! - `Scene::validate`, `Segment::bounds` and `Segment::centroid` never panic on what it reads;
//! - a scene it reads survives the writer: `ply_bytes` in each of the three encodings reads back
//!   to the same segments (ids, labels, env flags, points, colours) and camera. Warnings are
//!   not compared: the writer names every segment, so "unnamed segment" warnings vanish.
//!
//! No input is skipped: the bugs this target found (docs/fuzzing.md "Bugs found and fixed")
//! are fixed, so a plain run catches any of them coming back.

#![no_main]

use libfuzzer_sys::fuzz_target;
use rearrange_fuzz::scene::{ply_bytes, read_ply_bytes, PlyEncoding, Scene};

const ENCODINGS: [PlyEncoding; 3] = [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian];

fn same(a: &Scene, b: &Scene) -> bool {
    a.segments == b.segments && a.camera == b.camera
}

fuzz_target!(|data: &[u8]| {
    let Ok(scene) = read_ply_bytes(data) else {
        return;
    };
    let _ = scene.validate();
    for s in &scene.segments {
        let _ = s.bounds();
        let _ = s.centroid();
    }
    let _ = scene.env_points();
    let _ = scene.object_labels();
    for enc in ENCODINGS {
        let bytes = ply_bytes(&scene, enc);
        match read_ply_bytes(&bytes) {
            Ok(back) => assert!(same(&scene, &back), "{enc:?} round trip changed the scene:\nread:  {scene:?}\nagain: {back:?}"),
            Err(e) => panic!("{enc:?} round trip: the writer's output does not read back: {e}\nscene: {scene:?}"),
        }
    }
});
