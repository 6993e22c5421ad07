"""Repair of a take whose writer was killed: cut anywhere, keep every complete frame, close it."""

import builtins
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap import cli
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import kinect_xml as kx
from kiosk_mocap.formats import sidecar
from kiosk_mocap.skeleton import Take

SENSOR = {"model": "Kinect for Xbox 360 (1414)", "serial": "A00364A09611050A", "firmware": "2.0.0"}
FRAME_END = b"</SkeletonFrameHistory>"
TAIL = b"</ArrayOfSkeletonFrameHistory>\n"
REPO = Path(__file__).resolve().parents[1]


def make_take(count, seed=3) -> Take:
    rng = np.random.default_rng(seed)
    ticks = np.round(np.arange(count) * 1e7 / 30).astype(np.int64)
    positions = rng.uniform(-2.0, 2.0, (count, 20, 3)).astype(np.float32).astype(np.float64)
    return Take(ticks / 1e7, positions, rng.integers(0, 3, (count, 20)), {"sensor": SENSOR})


class Recording:
    """A take as its live writer leaves it: the final bytes, and the sidecar written at the
    start (status "recording"), which is what a killed recorder leaves beside it."""

    def __init__(self, folder: Path, count: int):
        self.take = make_take(count)
        path = folder / "source.xml"
        with kx.TakeWriter(path, meta={"sensor": SENSOR, "source": "kiosk"}) as writer:
            self.recording_sidecar = sidecar.sidecar_path(path).read_bytes()
            writer.append_many(self.take.times, self.take.positions, self.take.states)
        self.full = path.read_bytes()
        self.frame_ends = []               # offset just past each frame's closing tag
        at = 0
        while (at := self.full.find(FRAME_END, at)) >= 0:
            at += len(FRAME_END)
            self.frame_ends.append(at)
        assert len(self.frame_ends) == count
        path.unlink()
        sidecar.sidecar_path(path).unlink()

    def complete_frames(self, cut: int) -> int:
        return sum(end <= cut for end in self.frame_ends)

    def repaired_bytes(self, frames: int) -> bytes:
        """What the writer would have written had it been closed after `frames` frames."""
        return self.full[:self.frame_ends[frames - 1]] + b"\n" + TAIL

    def killed_at(self, folder: Path, cut: int, name: str = "TAKE.xml") -> Path:
        path = folder / name
        path.write_bytes(self.full[:cut])
        sidecar.sidecar_path(path).write_bytes(self.recording_sidecar)
        return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return Recording(tmp_path_factory.mktemp("recording"), 6)


@pytest.fixture
def scratch(tmp_path):
    """A folder for files rewritten thousands of times: tmpfs when there is one (speed only)."""
    if Path("/dev/shm").is_dir() and os.access("/dev/shm", os.W_OK):
        with tempfile.TemporaryDirectory(dir="/dev/shm") as folder:
            yield Path(folder)
    else:
        yield tmp_path


def assert_frames_equal(path: Path, take: Take, frames: int):
    back = kx.read_take(path)
    assert len(back) == frames
    np.testing.assert_array_equal(back.positions, take.positions[:frames])
    np.testing.assert_array_equal(back.states, take.states[:frames])
    np.testing.assert_array_equal(back.times, take.times[:frames])


def test_every_cut_over_two_frames(recording, scratch):
    ends = recording.frame_ends
    # From just before frame 2 ends to just after frame 4 ends: two whole frames, cut
    # mid-element, mid-number, mid-tag, between frames and inside the closing tags.
    first, last = ends[1] - 40, ends[3] + 40
    expected = {}
    for frames in range(1, 5):
        expected[frames] = recording.repaired_bytes(frames)
        path = scratch / f"expected{frames}.xml"
        path.write_bytes(expected[frames])
        assert_frames_equal(path, recording.take, frames)      # the expected files are right
    for cut in range(first, last + 1):
        path = recording.killed_at(scratch, cut)
        frames = recording.complete_frames(cut)
        assert kx.repair(path) == (frames, cut - ends[frames - 1]), cut
        assert path.read_bytes() == expected[frames], cut
        if cut % 211 == 0:
            record = sidecar.read_sidecar(path)
            assert record["frame_count"] == frames and record["status"] == "complete"
            assert record["sensor"] == SENSOR and record["meta"] == {"source": "kiosk"}
            assert record["repaired"]["bytes_removed"] == cut - ends[frames - 1]
            assert sidecar.verify(path)
    assert sorted(p.name for p in scratch.iterdir()) == sorted(
        ["TAKE.xml", "TAKE.json"] + [f"expected{n}.xml" for n in expected])


def test_random_cuts_across_the_whole_file(recording, scratch):
    rng = np.random.default_rng(11)
    cuts = rng.integers(recording.frame_ends[0], len(recording.full) - len(TAIL) - 1, 60)
    for cut in map(int, cuts):
        path = recording.killed_at(scratch, cut)
        frames = recording.complete_frames(cut)
        assert kx.repair(path) == (frames, cut - recording.frame_ends[frames - 1])
        assert_frames_equal(path, recording.take, frames)
        assert kx.repair(path) == (frames, 0)
    for cut in map(int, rng.integers(0, recording.frame_ends[0], 20)):
        path = recording.killed_at(scratch, cut)
        with pytest.raises(InputError, match="no complete frame|holds no XML element|empty"):
            kx.repair(path)
        assert path.read_bytes() == recording.full[:cut]


def test_scanning_back_in_small_blocks(recording, scratch, monkeypatch):
    # Blocks far smaller than a frame: tags fall across block boundaries everywhere.
    monkeypatch.setattr(kx.recovery, "_SCAN_BLOCK", 61)
    end = recording.frame_ends[2]
    for cut in range(end - 90, end + 90):
        path = recording.killed_at(scratch, cut)
        frames = recording.complete_frames(cut)
        assert kx.repair(path)[0] == frames
        assert path.read_bytes() == recording.repaired_bytes(frames)


def test_second_run_changes_nothing(recording, tmp_path):
    path = recording.killed_at(tmp_path, recording.frame_ends[3] + 1234)
    assert kx.repair(path) == (4, 1234)
    xml, json_text = path.read_bytes(), sidecar.sidecar_path(path).read_bytes()
    mtime = path.stat().st_mtime_ns
    assert kx.repair(path) == (4, 0)
    assert path.read_bytes() == xml and sidecar.sidecar_path(path).read_bytes() == json_text
    assert path.stat().st_mtime_ns == mtime
    assert kx.repair_take(path) == kx.RepairReport(4, 0, False, False)


def test_repaired_sidecar_keeps_the_recording_metadata(recording, tmp_path):
    path = recording.killed_at(tmp_path, recording.frame_ends[4] - 3)
    created = sidecar.read_sidecar(path)["created"]
    report = kx.repair_take(path)
    assert (report.frames_kept, report.xml_rewritten, report.sidecar_written) == (4, True, True)
    record = sidecar.read_sidecar(path)
    assert record["sensor"] == SENSOR and record["created"] == created
    assert record["frame_count"] == 4
    assert record["duration_s"] == pytest.approx(recording.take.times[3], abs=1e-7)
    assert record["measured_fps"] == pytest.approx(30.0, rel=1e-5)
    assert record["repaired"]["frames_kept"] == 4
    assert record["repaired"]["original_bytes"] == recording.frame_ends[4] - 3
    assert sidecar.verify(path)
    take = kx.read_take(path)
    assert take.meta["sensor"] == SENSOR and take.meta["source"] == "kiosk"


def test_complete_take_gets_its_missing_or_stale_sidecar_back(recording, tmp_path):
    path = tmp_path / "done.xml"
    path.write_bytes(recording.full)
    report = kx.repair_take(path)                               # no sidecar at all
    assert report == kx.RepairReport(6, 0, False, True)
    assert path.read_bytes() == recording.full
    assert sidecar.read_sidecar(path)["frame_count"] == 6 and sidecar.verify(path)
    sidecar.sidecar_path(path).write_bytes(recording.recording_sidecar)   # writer killed in close()
    assert kx.repair_take(path) == kx.RepairReport(6, 0, False, True)
    assert sidecar.read_sidecar(path)["sensor"] == SENSOR
    sidecar.sidecar_path(path).write_text("{ not json")
    report = kx.repair_take(path)
    assert report.sidecar_written and "unreadable" in report.sidecar_note
    assert sidecar.verify(path)
    assert kx.repair_take(path) == kx.RepairReport(6, 0, False, False)


def test_garbage_after_the_last_frame(recording, tmp_path):
    # A crash can leave zeros where the last blocks of the file should be.
    path = tmp_path / "zeros.xml"
    path.write_bytes(recording.full[:recording.frame_ends[4] + 300] + b"\0" * 5000)
    assert kx.repair(path) == (5, 5300)
    assert path.read_bytes() == recording.repaired_bytes(5)
    path.write_bytes(recording.full + b"\0" * 100)
    assert kx.repair(path)[0] == 6
    assert path.read_bytes() == recording.full


def test_a_last_frame_with_its_end_tag_but_broken_content_is_dropped(recording, tmp_path):
    ends = recording.frame_ends
    damaged = bytearray(recording.full[:ends[4] + 10])
    damaged[ends[4] - 2000: ends[4] - 1000] = b"\0" * 1000      # a lost block inside frame 5
    path = tmp_path / "hole.xml"
    path.write_bytes(bytes(damaged))
    assert kx.repair(path) == (4, len(damaged) - ends[3])
    assert path.read_bytes() == recording.repaired_bytes(4)


def test_damage_before_the_end_is_not_repaired(recording, tmp_path):
    ends = recording.frame_ends
    # Frames 1 and 2 are broken, frame 5 (the last complete one) is fine.
    data = recording.full[:ends[4] + 50].replace(b"<TrackingState>", b"<TrackingState>Trackd", 30)
    path = tmp_path / "bad.xml"
    path.write_bytes(data)
    with pytest.raises(InputError) as caught:
        kx.repair(path)
    error = caught.value
    first_state = kx.STATE_NAMES[recording.take.states[0, 0]]
    assert f"frame 1: joint HipCenter: unknown tracking state 'Trackd{first_state}'" in error.message
    assert error.line == data[:data.index(b"<TrackingState>")].count(b"\n") + 1
    assert "only trims a cut-off end" in error.hint
    assert path.read_bytes() == data
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.xml"]


@pytest.mark.parametrize("content, problem", [
    (b"", "the file is empty"),
    (b"HIERARCHY\nROOT Hips\n{\n", "not a Kinect take: it does not begin with an XML element"),
    (b'{"format": "kiosk-mocap take sidecar"}', "not a Kinect take"),
    (b'<?xml version="1.0"?>\n<bvh><frames/></bvh>\n', "the root element is <bvh>"),
    (b'<?xml version="1.0"?>\n<ArrayOfSkeletonFrameHistory/>\n', "has no frames"),
    (b'<?xml version="1.0"?>\n<ArrayOfSkeletonFrameHistory>\n  <SkeletonFrame', "no complete frame"),
    (b'<?xml version="1.0"?>\n<ArrayOfSkeletonFrameHistory>\n</ArrayOfSkeletonFrameHistory>\n',
     "has no frames"),
    ('<?xml version="1.0" encoding="UTF-16"?>\n<ArrayOfSkeletonFrameHistory>\n'.encode("utf-16"),
     "UTF-8 takes only"),
])
def test_what_is_not_a_take_is_refused(tmp_path, content, problem):
    path = tmp_path / "x.xml"
    path.write_bytes(content)
    with pytest.raises(InputError, match=problem) as caught:
        kx.repair(path)
    assert caught.value.path == str(path) and caught.value.exit_code == 2
    assert path.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.xml"]


def test_large_take_is_read_in_bounded_pieces(tmp_path, monkeypatch):
    # With 64 KiB blocks a 1.6 MB take stands in for a multi-GB one: the file is read once,
    # front to back, plus a few blocks, and never in one piece.
    monkeypatch.setattr(kx.recovery, "_SCAN_BLOCK", 1 << 16)
    path = tmp_path / "long.xml"
    kx.write_take(make_take(300), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 3000])
    reads = []
    real_open = builtins.open

    class Tracked:
        def __init__(self, stream):
            self.stream = stream

        def read(self, size=-1):
            block = self.stream.read(size)
            reads.append(len(block))
            return block

        def __getattr__(self, name):
            return getattr(self.stream, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.stream.close()

    def tracking_open(file, mode="r", *args, **kwargs):
        stream = real_open(file, mode, *args, **kwargs)
        return Tracked(stream) if "r" in mode and Path(file) == path else stream
    monkeypatch.setattr(kx.recovery, "open", tracking_open, raising=False)
    assert kx.repair(path)[0] == 299
    assert max(reads) <= (1 << 16) + 64
    assert sum(reads) <= len(data) + 5 * (1 << 16)


def test_command(recording, tmp_path, capsys):
    path = recording.killed_at(tmp_path, recording.frame_ends[2] + 77)
    assert cli.main(["repair", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"repaired {path}: kept 3 complete frames, dropped 77 bytes" in out
    assert "wrote the sidecar" in out
    assert cli.main(["repair", str(path)]) == 0
    assert f"{path} needed no repair: 3 frames" in capsys.readouterr().out


def test_command_refuses_what_it_cannot_repair(recording, tmp_path, capsys):
    path = recording.killed_at(tmp_path, recording.frame_ends[0] - 5)
    before = path.read_bytes()
    assert cli.main(["repair", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"kiosk-mocap repair: {path}: no complete frame to keep")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TAKE.json", "TAKE.xml"]


def test_command_as_a_program(recording, tmp_path):
    path = recording.killed_at(tmp_path, recording.frame_ends[1] + 10)
    run = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "repair", str(path)],
                         capture_output=True, text=True, cwd=REPO)
    assert run.returncode == 0, run.stderr
    assert "kept 2 complete frames" in run.stdout
    broken = tmp_path / "broken.xml"
    broken.write_text("<ArrayOfSkeletonFrameHistory><SkeletonFrameHistory><KeyTime>x</KeyTime>"
                      "</SkeletonFrameHistory>")
    run = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "repair", str(broken)],
                         capture_output=True, text=True, cwd=REPO)
    assert run.returncode == 2 and f"{broken}:1: no complete frame to keep" in run.stderr
    assert "is not valid: bad KeyTime: 'x' is not a TimeSpan" in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TAKE.json", "TAKE.xml", "broken.xml"]
