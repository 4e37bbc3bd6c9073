#!/usr/bin/env python3
"""Reference stable poses from trimesh, for `sim::stable` (test `matches_trimesh_fixture`).

Builds the same meshes as the Rust code (a box, a 32-sided cylinder and the catalog's
mustard_bottle loft, all centred on their centre of mass), runs
`trimesh.poses.compute_stable_poses` (no centre-of-mass sampling) and writes
tests/fixtures/trimesh_stable_poses.json: each shape's mesh and its poses as
(outward normal of the resting face in the object frame, probability), poses with the same
normal merged (trimesh works on hull triangles, the Rust code on merged planar facets).

Usage:  pip install trimesh numpy scipy networkx && python3 scripts/trimesh_stable_poses.py
"""
import json
import math
import os

import numpy as np
import trimesh

MM = 0.001
OUT = os.path.join(os.path.dirname(__file__), "..", "tests", "fixtures", "trimesh_stable_poses.json")


def loft(rings, segments):
    """Port of `sim::mesh::loft`: rings (z, ax, ay) bottom to top; zero radius = pole."""
    verts, start, pole = [], [], []
    for z, ax, ay in rings:
        if ax <= 0 and ay <= 0:
            pole.append(len(verts))
            start.append(None)
            verts.append((0.0, 0.0, z))
        else:
            pole.append(None)
            start.append(len(verts))
            for k in range(segments):
                th = 2 * math.pi * (k + 0.5) / segments
                verts.append((ax * math.cos(th), ay * math.sin(th), z))
    tris, n = [], segments
    for i in range(len(rings) - 1):
        p0, p1, s0, s1 = pole[i], pole[i + 1], start[i], start[i + 1]
        if p0 is not None and p1 is None:
            tris += [(p0, s1 + (k + 1) % n, s1 + k) for k in range(n)]
        elif p0 is None and p1 is not None:
            tris += [(p1, s0 + k, s0 + (k + 1) % n) for k in range(n)]
        elif p0 is None and p1 is None:
            for k in range(n):
                k1 = (k + 1) % n
                tris += [(s0 + k, s0 + k1, s1 + k1), (s0 + k, s1 + k1, s1 + k)]
    mesh = trimesh.Trimesh(np.array(verts), np.array(tris), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def centred(mesh):
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.center_mass)
    return mesh


def shapes():
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    r, h = 0.033, 0.101
    cylinder = loft([(0, 0, 0), (0, r, r), (h, r, r), (h, 0, 0)], 32)
    ax, ay = 29 * MM, 47.5 * MM
    mustard = loft(
        [
            (0, 0, 0),
            (0, ax - 3 * MM, ay - 3 * MM),
            (4 * MM, ax, ay),
            (130 * MM, ax, ay),
            (150 * MM, 16 * MM, 18 * MM),
            (155 * MM, 14 * MM, 14 * MM),
            (178 * MM, 14 * MM, 14 * MM),
            (190 * MM, 4 * MM, 4 * MM),
            (190 * MM, 0, 0),
        ],
        32,
    )
    return [("box", box), ("cylinder", cylinder), ("mustard_bottle", mustard)]


def stable(mesh):
    transforms, probs = trimesh.poses.compute_stable_poses(mesh, sigma=0.0, n_samples=1, threshold=0.0)
    merged = []
    for tf, p in zip(transforms, probs):
        # The transform puts the resting face on z = 0 facing down: R n = -z, so n = -R[2, :].
        n = -np.asarray(tf)[2, :3]
        n = n / np.linalg.norm(n)
        for m in merged:
            if np.dot(m[0], n) > 0.999:
                m[1] += float(p)
                break
        else:
            merged.append([n, float(p)])
    return [{"normal": [float(x) for x in n], "probability": p} for n, p in merged]


def main():
    out = {"generator": f"trimesh {trimesh.__version__} compute_stable_poses(sigma=0, n_samples=1)", "shapes": []}
    for name, mesh in shapes():
        mesh = centred(mesh)
        out["shapes"].append(
            {
                "name": name,
                "vertices": [[float(x) for x in v] for v in mesh.vertices],
                "triangles": [[int(i) for i in t] for t in mesh.faces],
                "poses": stable(mesh),
            }
        )
    with open(OUT, "w") as f:
        json.dump(out, f, indent=1)
    print("wrote", os.path.normpath(OUT))


if __name__ == "__main__":
    main()
