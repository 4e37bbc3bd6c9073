"""Plan where to put things on a shelf, from Python.

    import rearrange
    planner = rearrange.Planner()                       # loads the weights once
    scene = rearrange.read_ply("scenes/shelf.ply")      # or your own arrays
    plan = planner.plan(scene["points"], scene["segments"], scene["labels"],
                        "mustard left of can", env=scene["env"], camera=scene["camera"])
    plan["feasible"], plan["objects"][0]["transform"]

A plan is the plan JSON of the command line as a dict (docs/formats.md, "Plan JSON"): one
entry per object segment with a row-major 4x4 `transform` that maps each observed point `p`
to `T p`. An infeasible plan is a result (`plan["feasible"] is False`), not an exception; bad
input raises `ValueError`, a failure inside the planner `RuntimeError`.
"""

import json

import numpy as np

from . import _rearrange

__all__ = ["Planner", "read_ply"]


def _options(seed, samples, top, retries, settle, move, up=None, camera_to_world=None):
    options = {"seed": int(seed)}
    for key, value in (("samples", samples), ("top", top), ("retries", retries)):
        if value is not None:
            options[key] = int(value)
    if settle is not None:
        options["settle"] = bool(settle)
    if move is not None:
        options["move"] = [str(m) for m in move]
    if up is not None:
        options["up"] = [float(v) for v in np.asarray(up, dtype=float).reshape(3)]
    if camera_to_world is not None:
        options["camera_to_world"] = np.asarray(camera_to_world, dtype=float).reshape(4, 4).tolist()
    return json.dumps(options)


class Planner:
    """The planner with its weights loaded once; `plan` and `plan_file` may be called many times."""

    def __init__(self, model=None, samples=None):
        """Loads `model` (default: the shipped prior, found from any directory) with
        `samples` candidates per round (default 32)."""
        self._native = _rearrange.NativePlanner(None if model is None else str(model), samples)

    def plan(self, points, segments, labels, goal, env=(0,), camera=None, seed=0,
             samples=None, top=None, retries=None, settle=None, move=None, up=None,
             camera_to_world=None):
        """Plans `goal` on a segmented cloud.

        points: (N, 3) array of x, y, z in any rigid frame (metres; the shelf frame is found
        from the points, docs/formats.md "Frames"); segments: (N,) integer segment id per
        point; labels: {segment id: label} for the objects; env: the shelf's segment ids;
        camera: the viewpoint (x, y, z) or None; up: the up direction in the points' frame;
        camera_to_world: a 4x4 from the points' frame (the camera's) to a z-up world.
        Returns the plan as a dict, its transforms in the points' frame.
        """
        pts = np.ascontiguousarray(points, dtype="<f4")
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), not {pts.shape}")
        seg = np.asarray(segments)
        if seg.ndim != 1 or seg.shape[0] != pts.shape[0]:
            raise ValueError(f"segments must have shape ({pts.shape[0]},), not {seg.shape}")
        if seg.size and (not np.issubdtype(seg.dtype, np.integer) or seg.min() < 0):
            raise ValueError("segments must be non-negative integers")
        seg = np.ascontiguousarray(seg, dtype="<u4")
        names = json.dumps({str(int(k)): str(v) for k, v in dict(labels).items()})
        cam = None if camera is None else [float(c) for c in camera]
        text = self._native.plan_buffers(pts.tobytes(), seg.tobytes(), names, [int(e) for e in env],
                                         cam, str(goal), _options(seed, samples, top, retries, settle, move, up, camera_to_world))
        return json.loads(text)

    def plan_file(self, path, goal, seed=0, samples=None, top=None, retries=None, settle=None, move=None,
                  up=None, camera_to_world=None):
        """Plans `goal` on the scene PLY at `path` (docs/formats.md, "Scene PLY")."""
        return json.loads(self._native.plan_file(str(path), str(goal), _options(seed, samples, top, retries, settle, move, up, camera_to_world)))


def read_ply(path):
    """Reads a scene PLY into {"points": (N, 3) float32, "segments": (N,) uint32,
    "labels": {id: label}, "env": [ids], "camera": (x, y, z) or None}."""
    points, segments, labels, env, camera = _rearrange.read_ply_buffers(str(path))
    return {
        "points": np.frombuffer(points, dtype="<f4").reshape(-1, 3),
        "segments": np.frombuffer(segments, dtype="<u4"),
        "labels": {int(k): v for k, v in json.loads(labels).items()},
        "env": list(env),
        "camera": None if camera is None else tuple(camera),
    }
