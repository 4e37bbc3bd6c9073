#!/usr/bin/env python3
"""Processes YCB scans into the project's object assets (assets/ycb/).

For each object listed in GROUPS: weld vertices, repair non-manifold edges, close holes,
quadric-decimate to TARGET_FACES triangles (topology preserved), close again, and check the
result is a closed, consistently wound surface; if it is not (or for objects marked `hull`),
its convex hull is used instead. The mesh is written in the scan's own axes (z up as scanned),
re-centred on its centre of mass. Concave objects also get a convex decomposition (CoACD) for
collisions: assets/ycb/<label>.hulls.json, a list of convex pieces, each a list of [x, y, z].

Writes assets/ycb/<label>.ply (binary little-endian PLY: float x, y, z; uchar/int faces) and
assets/ycb/objects.json (label, YCB id, group, mass, faces, how the surface was closed).

Usage:  pip install trimesh numpy scipy networkx pymeshlab coacd
        python3 scripts/process_ycb.py /path/to/ycb   # the folder holding <id>.ply and objects.json
"""
import json
import os
import sys

import numpy as np
import pymeshlab
import trimesh

TARGET_FACES = 2000
# A mesh whose volume is below this share of its hull's gets a convex decomposition.
CONCAVE_RATIO = 0.75
COACD_THRESHOLD = 0.04
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "assets", "ycb")

# label: (YCB id, group). Groups: "catalogue" (the planner knows these shapes), "training"
# (seen only in training data, as unknown objects), "leave_out" (never trained on, never in
# the catalogue: the real-scan evaluation's unseen objects).
GROUPS = {
    "master_chef_can": ("002_master_chef_can", "catalogue"),
    "cracker_box": ("003_cracker_box", "catalogue"),
    "sugar_box": ("004_sugar_box", "catalogue"),
    "tomato_soup_can": ("005_tomato_soup_can", "catalogue"),
    "mustard_bottle": ("006_mustard_bottle", "catalogue"),
    "tuna_fish_can": ("007_tuna_fish_can", "catalogue"),
    "pudding_box": ("008_pudding_box", "catalogue"),
    "gelatin_box": ("009_gelatin_box", "catalogue"),
    "potted_meat_can": ("010_potted_meat_can", "catalogue"),
    "banana": ("011_banana", "catalogue"),
    "apple": ("013_apple", "catalogue"),
    "orange": ("017_orange", "catalogue"),
    "bleach_cleanser": ("021_bleach_cleanser", "catalogue"),
    "bowl": ("024_bowl", "catalogue"),
    "mug": ("025_mug", "catalogue"),
    "wood_block": ("036_wood_block", "catalogue"),
    "foam_brick": ("061_foam_brick", "catalogue"),
    "golf_ball": ("058_golf_ball", "training"),
    "strawberry": ("012_strawberry", "training"),
    "marker": ("040_large_marker", "training"),
    "screwdriver": ("043_phillips_screwdriver", "training"),
    "baseball": ("055_baseball", "training"),
    "tumbler": ("065-b_cups", "training"),
    "toy_brick": ("073-b_lego_duplo", "training"),
    "plum": ("018_plum", "leave_out"),
    "softball": ("054_softball", "leave_out"),
    "racquetball": ("057_racquetball", "leave_out"),
    "stacking_cup": ("065-h_cups", "leave_out"),
    "duplo": ("073-d_lego_duplo", "leave_out"),
    "toy_blocks": ("070-a_colored_wood_blocks", "leave_out"),
}


def closed(mesh):
    return mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def process(path):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    ms.meshing_merge_close_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_repair_non_manifold_edges()
    ms.meshing_repair_non_manifold_vertices()
    ms.meshing_close_holes(maxholesize=2000)
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=TARGET_FACES, preservetopology=True, preserveboundary=True, preservenormal=True, planarquadric=True
    )
    ms.meshing_repair_non_manifold_edges()
    ms.meshing_close_holes(maxholesize=2000)
    m = ms.current_mesh()
    mesh = trimesh.Trimesh(m.vertex_matrix(), m.face_matrix(), process=True)
    mesh.fix_normals()
    return mesh


def write_ply(path, vertices, faces):
    with open(path, "wb") as f:
        head = (
            "ply\nformat binary_little_endian 1.0\n"
            f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
        )
        f.write(head.encode("ascii"))
        f.write(np.asarray(vertices, dtype="<f4").tobytes())
        rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
        rec["n"] = 3
        rec["i"] = faces
        f.write(rec.tobytes())


def main(src):
    import coacd

    coacd.set_log_level("error")
    meta = {o["id"]: o for o in json.load(open(os.path.join(src, "objects.json")))["objects"]}
    os.makedirs(OUT, exist_ok=True)
    rows = []
    for label, (ycb_id, group) in GROUPS.items():
        scan = trimesh.load(os.path.join(src, ycb_id + ".ply"), process=True)
        mesh = process(os.path.join(src, ycb_id + ".ply"))
        surface = "decimated"
        if not closed(mesh) or len(mesh.faces) > 2 * TARGET_FACES:
            # Decimation did not give a closed surface: fall back to the convex hull of the
            # scan, decimated (a hull is closed by construction).
            hull = scan.convex_hull
            mesh = hull if len(hull.faces) <= 2 * TARGET_FACES else trimesh.Trimesh(*_decimate_hull(hull), process=True)
            surface = "convex_hull"
        assert closed(mesh), label
        com = mesh.center_mass
        mesh.apply_translation(-com)
        ratio = mesh.volume / mesh.convex_hull.volume
        pieces = None
        if ratio < CONCAVE_RATIO:
            parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=COACD_THRESHOLD, seed=0)
            pieces = [np.round(v, 5).tolist() for v, _ in parts]
            with open(os.path.join(OUT, label + ".hulls.json"), "w") as f:
                json.dump(pieces, f, separators=(",", ":"))
        write_ply(os.path.join(OUT, label + ".ply"), mesh.vertices, mesh.faces)
        rows.append(
            {
                "label": label,
                "ycb_id": ycb_id,
                "group": group,
                "mass_kg": meta[ycb_id]["mass_kg"],
                "faces": int(len(mesh.faces)),
                "surface": surface,
                "volume_cm3": round(float(mesh.volume) * 1e6, 1),
                "hull_ratio": round(float(ratio), 3),
                "convex_pieces": len(pieces) if pieces else 0,
                "extents_mm": [round(float(e) * 1000, 1) for e in mesh.extents],
            }
        )
        print(f"{label:18s} {group:9s} {surface:11s} faces={len(mesh.faces)} vol/hull={ratio:.2f} pieces={len(pieces) if pieces else 0}")
    with open(os.path.join(OUT, "objects.json"), "w") as f:
        json.dump({"source": "YCB Object and Model Set (CC BY 4.0), google_16k scans; see NOTICE.md", "objects": rows}, f, indent=1)


def _decimate_hull(hull):
    import fast_simplification

    v, f = fast_simplification.simplify(hull.vertices.astype(np.float32), hull.faces, target_count=TARGET_FACES)
    return trimesh.Trimesh(v, f).convex_hull.vertices, trimesh.Trimesh(v, f).convex_hull.faces


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join("..", "shared", "ycb"))
