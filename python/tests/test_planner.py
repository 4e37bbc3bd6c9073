"""The Python package against the shipped model and scenes (run by .ci/run with pytest)."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import rearrange

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHELF = ROOT / "scenes" / "shelf.ply"
# The command-line binary the package's plans are compared with (scripts/test.sh builds it).
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", pathlib.Path.home() / ".cache" / "rearrange-target"))
BIN = pathlib.Path(os.environ.get("REARRANGE_BIN", TARGET / "release" / "rearrange"))


@pytest.fixture(scope="module")
def planner():
    return rearrange.Planner()


def test_read_ply_gives_arrays(planner):
    scene = rearrange.read_ply(SHELF)
    assert scene["points"].dtype == np.float32 and scene["points"].shape[1] == 3
    assert scene["segments"].shape == (scene["points"].shape[0],)
    assert scene["labels"][1] == "mustard_bottle" and scene["env"] == [0]
    assert scene["camera"] is not None


def test_arrays_plan_like_the_file_and_the_command_line(planner):
    scene = rearrange.read_ply(SHELF)
    from_arrays = planner.plan(scene["points"], scene["segments"].astype(np.int64), scene["labels"], "mustard left of can",
                               env=scene["env"], camera=scene["camera"])
    from_file = planner.plan_file(SHELF, "mustard left of can")
    assert BIN.is_file(), f"{BIN}: build the binary first (cargo build --release) or set REARRANGE_BIN"
    cli = subprocess.run([str(BIN), "--scene", str(SHELF), "--goal", "mustard left of can", "--json"],
                         capture_output=True, text=True, check=True)
    assert from_arrays["feasible"] is True
    for plan in (from_arrays, from_file):
        plan.pop("timing_ms")
        plan.pop("scene")
    assert from_arrays == from_file
    moved = [o for o in from_arrays["objects"] if o["moved"]]
    assert [o["label"] for o in moved] == ["mustard_bottle"]
    assert len(moved[0]["transform"]) == 4
    expected = json.loads(cli.stdout)
    expected.pop("timing_ms")
    expected.pop("scene")
    assert from_file == expected


def test_an_infeasible_plan_is_a_result(planner):
    plan = planner.plan_file(ROOT / "scenes" / "three_objects.ply",
                             "foam brick on top of master chef can and wood block on top of foam brick", retries=0)
    assert plan["feasible"] is False and plan["rejected_by"]


def test_bad_input_raises_value_error(planner):
    scene = rearrange.read_ply(SHELF)
    with pytest.raises(ValueError, match="spaceship"):
        planner.plan_file(SHELF, "put the spaceship left of the can")
    with pytest.raises(ValueError, match="shape"):
        planner.plan(scene["points"][:, :2], scene["segments"], scene["labels"], "mustard left of can")
    with pytest.raises(ValueError, match="no such file|cannot read"):
        rearrange.read_ply(ROOT / "scenes" / "missing.ply")


def test_points_in_a_turned_frame_plan_in_that_frame(planner):
    scene = rearrange.read_ply(SHELF)
    # A robot base frame: the shelf turned 90° about up and shifted; camera moved with it.
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    shift = np.array([1.5, -0.5, 0.3])
    points = scene["points"] @ turn.T + shift
    camera = np.asarray(scene["camera"]) @ turn.T + shift
    plan = planner.plan(points, scene["segments"], scene["labels"], "mustard left of can",
                        env=scene["env"], camera=camera, up=[0, 0, 1])
    assert plan["feasible"] and plan["frame"]["up_from"] == "up_hint"
    assert np.allclose(plan["frame"]["into"], [0, 1, 0], atol=0.01)
    with pytest.raises(ValueError, match="up direction"):
        planner.plan(points, scene["segments"], scene["labels"], "mustard left of can",
                     env=scene["env"], camera=camera, up=[1, 0, 1])
