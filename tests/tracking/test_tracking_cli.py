"""train-tracker, track and eval-tracker on real motion capture, and their bad inputs."""

import json
import subprocess
import sys

import numpy as np
import pytest

from kiosk_mocap.cli import main
from kiosk_mocap.formats.kinect_xml import read_take
from kiosk_mocap.tracking.model import SHIPPED, TrackerModel
from realdata import DATA

TRAIN = DATA / "cmu" / "cmu_01_02.bvh"
WALK = DATA / "cmu" / "cmu_08_02.bvh"


def test_small_training_run_is_reproducible_and_loads_without_sklearn(tmp_path):
    pytest.importorskip("sklearn")
    a, b, c = tmp_path / "a.npz", tmp_path / "b.npz", tmp_path / "c.npz"
    args = ["train-tracker", "--motions", str(TRAIN), "--frames", "24", "--pixels", "60",
            "--depth", "8", "--pool", "40", "--tried", "10", "--seed", "5", "--heading", "60",
            "--quiet"]
    assert main(args + ["--trees", "2", "-o", str(a)]) == 0
    assert main(args + ["--trees", "2", "--jobs", "2", "-o", str(b)]) == 0
    assert main(args + ["--trees", "3", "-o", str(c)]) == 0
    ma, mb, mc = TrackerModel.load(a), TrackerModel.load(b), TrackerModel.load(c)
    # the same model however many trees are grown at once
    for k, v in ma.forest.arrays().items():
        np.testing.assert_array_equal(v, mb.forest.arrays()[k])
    np.testing.assert_array_equal(ma.push_m, mb.push_m)
    # each tree grows on its own frames from the seed and its number: a 3-tree run's first
    # two trees are the 2-tree run's, node for node
    nodes = mc.forest.roots[2]
    assert nodes == len(ma.forest.feature) and mc.forest.trees == 3
    for k in ("feature", "threshold", "left", "right"):
        np.testing.assert_array_equal(mc.forest.arrays()[k][:nodes], ma.forest.arrays()[k])
    leaves = len(ma.forest.leaf_probs)
    np.testing.assert_array_equal(mc.forest.leaf_probs[:leaves], ma.forest.leaf_probs)
    # so a forest grows in stages: the 2-tree model extended to 3 is the 3-tree model
    d = tmp_path / "d.npz"
    assert main(args + ["--trees", "3", "--extend", str(a), "-o", str(d)]) == 0
    md = TrackerModel.load(d)
    for k, v in mc.forest.arrays().items():
        np.testing.assert_array_equal(md.forest.arrays()[k], v)
    np.testing.assert_array_equal(md.push_m, mc.push_m)
    np.testing.assert_array_equal(md.blend, mc.blend)
    np.testing.assert_array_equal(md.part_weight, mc.part_weight)
    assert md.meta["options"] == mc.meta["options"] and md.forest.depth == mc.forest.depth
    # and a tree differs from the next (its own frames, its own random features)
    assert not np.array_equal(ma.forest.feature[:ma.forest.roots[1]][:50],
                              ma.forest.feature[ma.forest.roots[1]:][:50])
    assert ma.forest.trees == 2 and ma.forest.depth <= 8
    assert ma.meta["trained_on"] == ["cmu_01_02.bvh"]
    assert ma.meta["options"]["heading_deg"] == 60.0
    # learned from this small forest's own output: its torso (large parts, found even by a
    # weak forest) lies some centimetres behind the surface it sees
    assert np.isfinite(ma.push_m).all() and ((ma.push_m[:3] > 0.02) & (ma.push_m[:3] < 0.2)).all()
    # the proposals' offsets relearned for the model's forest (no tree grown) are the same
    from kiosk_mocap.tracking.training import TrainOptions, relearn_offsets
    opts = TrainOptions(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in ma.meta["options"].items()})
    again = relearn_offsets(ma, [TRAIN], opts)
    np.testing.assert_array_equal(again.push_m, ma.push_m)
    np.testing.assert_array_equal(again.blend, ma.blend)
    np.testing.assert_array_equal(again.part_weight, ma.part_weight)
    assert again.pelvis_width_m == ma.pelvis_width_m
    weight = again.part_weight
    assert weight[0] == 1.0 and not np.allclose(weight, 1.0)   # no pixel is background
    # the training bodies' pelvis, 1.45-1.95 m tall, girth 0.8-1.35: 2 x 0.165 m across at
    # 1.7 m and girth 1 (`body.model.build_body`), of which the 10-90 % range of the
    # pixels the forest is sure of spans a half to three quarters (the shipped model's
    # forests: 0.18 m); the arms hide some of it
    assert 0.12 < ma.pelvis_width_m < 0.30
    # the cut-off forest: its own trees on their own frames, added in a later run as well
    e, f = tmp_path / "e.npz", tmp_path / "f.npz"
    cut = ["--trees", "2", "--cut-trees", "1", "--cut-frames", "8"]
    assert main(args + cut + ["-o", str(e)]) == 0
    assert main(args + cut + ["--extend", str(a), "-o", str(f)]) == 0
    me, mf = TrackerModel.load(e), TrackerModel.load(f)
    assert me.cut_forest.trees == 1 and me.meta["options"]["cut_trees"] == 1
    assert me.cut_width_m == 0.10                   # a head cut off or more, by default
    for k, v in me.cut_forest.arrays().items():
        np.testing.assert_array_equal(mf.cut_forest.arrays()[k], v)
    for k, v in ma.forest.arrays().items():          # the forest is the 2-tree run's
        np.testing.assert_array_equal(me.forest.arrays()[k], v)
    for got, want in ((mf.push_m, me.push_m), (mf.blend, me.blend),
                      (me.part_weight, ma.part_weight)):
        np.testing.assert_array_equal(got, want)
    assert mf.meta["options"] == me.meta["options"]
    # another cut width is another cut-off forest: its frames are other ones
    g = tmp_path / "g.npz"
    assert main(args + cut + ["--cut-width", "0.3", "-o", str(g)]) == 0
    mg = TrackerModel.load(g)
    assert mg.cut_width_m == 0.3 and mg.meta["options"]["cut_width_m"] == 0.3
    assert not np.array_equal(mg.cut_forest.feature, me.cut_forest.feature)
    # the run-time tracker loads and runs a model without importing scikit-learn
    code = ("import sys, numpy as np\n"
            "from kiosk_mocap.tracking.model import TrackerModel\n"
            "from kiosk_mocap.tracking.tracker import Tracker\n"
            "from kiosk_mocap.body.camera import kinect_intrinsics\n"
            "import kiosk_mocap.commands.track\n"
            f"t = Tracker(kinect_intrinsics(320), TrackerModel.load({str(e)!r}))\n"
            "for _ in range(3): t.update(np.full((240, 320), 3000, np.uint16))\n"
            "assert 'sklearn' not in sys.modules, 'sklearn imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("change, message", [
    (["--trees", "2"], "has 2 trees and 0 cut-off trees already"),
    (["--trees", "1", "--cut-trees", "1"], "has 2 trees and 0 cut-off trees already"),
    (["--trees", "3", "--seed", "6"], "other options (seed 5)"),
    (["--trees", "3", "--motions", str(WALK)], "other motions (cmu_01_02.bvh)"),
    (["--trees", "3"], "does not say how it was trained"),
])
def test_extend_refuses_a_model_it_would_not_reproduce(tmp_path, capsys, change, message):
    pytest.importorskip("sklearn")
    a, out = tmp_path / "a.npz", tmp_path / "out.npz"
    args = ["train-tracker", "--motions", str(TRAIN), "--frames", "6", "--pixels", "30",
            "--depth", "4", "--pool", "20", "--tried", "5", "--seed", "5", "--quiet"]
    assert main(args + ["--trees", "2", "-o", str(a)]) == 0
    if "how it was trained" in message:                 # a model file with no training record
        m = TrackerModel.load(a)
        m.meta, m.forest.meta = {}, {}
        m.save(a)
    capsys.readouterr()
    assert main(args + change + ["--extend", str(a), "-o", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / ".out.npz.part").exists()


def test_shipped_model_is_small_and_loads():
    assert SHIPPED.is_file() and SHIPPED.stat().st_size < 30e6
    m = TrackerModel.load()
    assert m.forest.trees >= 3 and m.forest.classes == 32
    assert m.cut_forest.trees >= 1 and m.cut_forest.classes == 32
    assert all(name.startswith("cmu_01_") for name in m.meta["trained_on"])


def test_track_writes_a_take(recording, tmp_path):
    out, raw = tmp_path / "take.xml", tmp_path / "raw.xml"
    assert main(["track", str(recording), "-o", str(out), "--raw-output", str(raw)]) == 0
    take, raw_take = read_take(out), read_take(raw)
    truth = read_take(recording / "truth.xml")
    assert len(take) == len(truth) == len(raw_take) == 45
    np.testing.assert_array_equal(take.states, raw_take.states)
    tracked = take.states == 2
    assert tracked.any(axis=1)[20:].all()          # a skeleton once the background is known
    err = np.linalg.norm(raw_take.positions - truth.positions, axis=2)
    # plausible: joints reported Tracked are mostly near the truth
    assert np.median(err[tracked]) < 0.15
    assert take.meta["tracker"]["smoothing"] == "default"


@pytest.mark.parametrize("extra, message", [
    (["--smoothing", "wobbly"], "preset"),
    (["--model", "MISSING"], "model"),
])
def test_track_bad_options_exit_2_and_write_nothing(recording, tmp_path, capsys, extra, message):
    out = tmp_path / "take.xml"
    extra = [str(tmp_path / "nope.npz") if e == "MISSING" else e for e in extra]
    assert main(["track", str(recording), "-o", str(out)] + extra) == 2
    assert not out.exists() and not any(tmp_path.iterdir())
    assert message in capsys.readouterr().err


def test_track_not_a_recording(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "t.xml"
    assert main(["track", str(tmp_path / "empty"), "-o", str(out)]) == 2
    assert main(["track", str(tmp_path / "missing"), "-o", str(out)]) == 2
    assert not out.exists()


def test_eval_tracker_json(capsys):
    assert main(["eval-tracker", str(WALK), "--distances", "2.5", "--yaws", "0",
                 "--bodies", "3", "--frames", "40", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frames"] > 0 and 0.0 <= r["all_within_10cm"] <= 1.0
    assert set(r["joints"]) >= {"Head", "FootRight"}
    assert r["median_track_ms"] > 0 and r["median_segment_ms"] > 0
    assert r["joints"]["Head"]["within_10cm"] is not None
    assert r["cut_at_top"]["frames"] + r["not_cut_at_top"]["frames"] == r["frames"]
    # both lead-ins by default: the empty room first (the figures on top) and the performer
    # in view from the first frame, each measured apart
    assert r["settings"]["lead_in"] == "both"
    walk_in, in_view = r["by_lead_in"]["empty"], r["by_lead_in"]["none"]
    assert walk_in["all_within_10cm"] == r["all_within_10cm"]
    assert in_view["frames"] == walk_in["frames"] and in_view["all_within_10cm"] > 0.5
    assert 0.0 < r["tracked_share_of_within"] <= 1.0
    assert set(r["torso_within_10cm_by_distance"]) and all(
        0.0 <= v <= 1.0 for v in r["torso_within_10cm_by_distance"].values())


def test_eval_tracker_sensor_set_up(capsys):
    # a 1.88 m performer 2.5 m from a level sensor 0.8 m high: the top of the view cuts them
    # off in some frames; tilted up 8 degrees, in fewer
    args = ["eval-tracker", str(WALK), "--distances", "2.5", "--yaws", "0", "--bodies", "13",
            "--frames", "60", "--json"]
    cut = {}
    for tilt in ("0", "8"):
        assert main(args + ["--tilt", tilt]) == 0
        r = json.loads(capsys.readouterr().out)
        assert r["settings"]["tilt_deg"] == float(tilt) and r["settings"]["sensor_height"] == 0.8
        cut[tilt] = r["cut_at_top"]["frames"]
    assert 0 < cut["8"] < cut["0"]
    assert main(args + ["--tilt", "70"]) == 2
    assert "tilt must be within -60..60 degrees" in capsys.readouterr().err


def test_eval_tracker_bad_input(tmp_path, capsys):
    bad = tmp_path / "x.bvh"
    bad.write_text("not a bvh")
    assert main(["eval-tracker", str(bad)]) == 2
    assert main(["eval-tracker", str(WALK), "--score-range", "3,1"]) == 2


def test_the_pelvis_push_in_follows_the_persons_width():
    from kiosk_mocap.body.motion import Motion
    from kiosk_mocap.body.noise import sense
    from kiosk_mocap.body.scene import render_people
    from kiosk_mocap.body.stage import StageOptions, body_shape, build_sequence
    from kiosk_mocap.tracking.tracker import SCALED_PUSH, Tracker
    model = TrackerModel.load()
    motion = Motion.load(WALK)
    scale = {}
    for body in (25, 28):        # 1.53 m tall, girth 0.80; 1.88 m, girth 1.29
        seq = build_sequence(motion, StageOptions(distance=2.5, body=body, seed=3,
                                                  width=320))
        tracker = Tracker(seq.camera.intrinsics, model)
        empty = render_people(seq.background, [])
        for _ in range(10):
            tracker.update(sense(empty.depth, empty.cos, seq.camera, seq.model, seq.noise,
                                 seq.rng).mm)
        for k in range(40):
            if k < tracker.min_width_frames:       # not measured yet: the model's own
                np.testing.assert_array_equal(tracker.push_m(), model.push_m)
            tracker.update(seq.frame(k).mm)
        push = tracker.push_m()
        others = np.setdiff1d(np.arange(20), SCALED_PUSH)
        np.testing.assert_array_equal(push[others], model.push_m[others])
        ratio = push[SCALED_PUSH] / model.push_m[SCALED_PUSH]
        assert np.ptp(ratio) < 1e-12
        shape = body_shape(body)
        scale[body] = ratio[0], shape.height * shape.girth
    # the pelvis's depth goes with height x girth (`body.model.build_body`), 1.97 times as
    # much for the one body as for the other: the push-in found for them is in that
    # proportion within a fifth (a narrow pelvis's pixels read a little wide, as the
    # development walks showed: 1.7 here), and each body's on its side of the model's
    scale_28, scale_25 = scale[28][0], scale[25][0]
    assert scale_28 / scale_25 == pytest.approx(scale[28][1] / scale[25][1], rel=0.2)
    assert 0.6 < scale_25 < 0.95 and 1.1 < scale_28 < 1.6


def test_eval_tracker_runs_every_option_its_help_offers(capsys):
    # A real sensor delivers 640x480, which the tracker halves: --width 640 goes that way,
    # the segmentation timed alone included. Every option of the parser is given here once.
    from kiosk_mocap.commands import eval_tracker
    options = {"--distances": "2.2", "--yaws": "10", "--bodies": "average", "--sensor-height": "0.9",
               "--tilt": "2", "--noise": "none", "--score-range": "0.5,6", "--frames": "3",
               "--model": str(SHIPPED), "--smoothing": "none", "--width": "640",
               "--lead-in": "none", "--frame-gaps": "2"}
    parser = eval_tracker.add_parser(__import__("argparse").ArgumentParser().add_subparsers(),
                                     "eval-tracker")
    offered = {s for a in parser._actions for s in a.option_strings if s.startswith("--")}
    assert offered - {"--help"} == set(options) | {"--json"}
    args = ["eval-tracker", str(WALK)] + [x for pair in options.items() for x in pair]
    assert main(args + ["--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["settings"]["width"] == 640 and r["settings"]["noise"] == "none"
    assert r["settings"]["bodies"] == ["average"] and r["settings"]["smoothing"] == "none"
    assert r["frames"] > 0 and r["median_segment_ms"] > 0
    assert list(r["by_lead_in"]) == ["none"] and r["settings"]["frame_gaps"] == 2
    assert main(args) == 0                       # and the printed table
    out = capsys.readouterr().out
    assert "HipCenter" in out and "Traceback" not in out
