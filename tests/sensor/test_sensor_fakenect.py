import json
import os
import struct

import numpy as np
import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import fakenect as F
from kiosk_mocap.sensor.state import TiltState
from kiosk_mocap.sensor.virtual import REALISTIC_CALIBRATION


def _frame(seed):
    return np.random.default_rng(seed).integers(0, 2048, (480, 640)).astype(np.uint16)


def test_writer_reader_round_trip(tmp_path):
    out = tmp_path / "rec"
    frames = [_frame(i) for i in range(3)]
    with F.FakenectWriter(out, REALISTIC_CALIBRATION) as w:
        for i, f in enumerate(frames):
            w.write_depth(f, timestamp=1000 + i * 2_000_000, walltime=1700000000.5 + i / 30)
            w.write_tilt(TiltState(-12, 815, 40, -6, 0), 1000 + i * 2_000_000,
                         1700000000.51 + i / 30)
        assert not out.exists()            # nothing visible until it is whole
    r = F.FakenectReader(out)
    got = list(r.depth_frames())
    assert [e.timestamp for e, _ in got] == [1000, 2_001_000, 4_001_000]
    assert all(np.array_equal(a, b) for (_, a), b in zip(got, frames))
    assert [s for _, s in r.tilt_states()][0] == TiltState(-12, 815, 40, -6, 0)
    cal = r.calibration
    assert cal.const_shift == REALISTIC_CALIBRATION.const_shift
    assert cal.zero_plane == REALISTIC_CALIBRATION.zero_plane
    assert cal.reg_info["ax"] == REALISTIC_CALIBRATION.reg_info["ax"]


def test_failed_recording_leaves_nothing(tmp_path):
    out = tmp_path / "rec"
    with pytest.raises(RuntimeError):
        with F.FakenectWriter(out) as w:
            w.write_depth(_frame(0), 1)
            raise RuntimeError("boom")
    assert not out.exists()
    assert os.listdir(tmp_path) == []


def _libfreenect_recording(path):
    """A recording laid out byte for byte as libfreenect's fakenect/record.c writes one:
    sprintf("%c-%f-%u.%s"), "P5 %d %d 65535\\n" + the raw host-order u16 buffer, the raw
    12-byte freenect_raw_tilt_state, RGB .ppm frames interleaved, parson's pretty JSON."""
    os.mkdir(path)
    names = []
    frames = []
    for i in range(3):
        t = 1325376000.0 + i * 0.033367
        ts = 4294000000 + i * 2002000 & 0xFFFFFFFF       # wraps past 2**32
        raw = _frame(10 + i)
        frames.append((ts, raw))
        name = "d-%f-%u.%s" % (t, ts, "pgm")
        with open(os.path.join(path, name), "wb") as f:
            f.write(b"P5 640 480 65535\n" + raw.astype("<u2").tobytes())
        names.append(name)
        rgb = "r-%f-%u.%s" % (t + 0.01, ts + 1000, "ppm")
        with open(os.path.join(path, rgb), "wb") as f:
            f.write(b"P6 640 480 255\n" + bytes(640 * 480 * 3))
        names.append(rgb)
        acc = "a-%f-%u.%s" % (t + 0.02, ts + 1000, "dump")
        with open(os.path.join(path, acc), "wb") as f:
            f.write(struct.pack("<hhhbxi", 3, -820 + i, 15, 4, 0))
        names.append(acc)
    with open(os.path.join(path, "INDEX.txt"), "w") as f:
        f.write("".join(n + "\n" for n in names))
    with open(os.path.join(path, "device.json"), "w") as f:
        f.write("""{
    "reg_info": {
        "ax": 1178,
        "bx": -2330,
        "cx": 61,
        "dx": -3286,
        "ay": 1032,
        "by": 1118,
        "cy": 29,
        "dy": -1136,
        "dx_start": 3413,
        "dy_start": 8986,
        "dx_beta_start": 14273,
        "dy_beta_start": 0,
        "dx_beta_inc": 0,
        "dy_beta_inc": 0,
        "dxdx_start": 2053,
        "dxdy_start": -31,
        "dydx_start": 15,
        "dydy_start": 1985,
        "dxdxdx_start": 8,
        "dydxdx_start": 21,
        "dxdxdy_start": 5,
        "dydxdy_start": -54,
        "dydydx_start": 8,
        "dydydy_start": 19,
        "pad_info": {
            "start_lines": 0,
            "end_lines": 0,
            "cropping_lines": 0
        },
        "zero_plane_info": {
            "dcmos_emitter_distance": 7.5,
            "dcmos_rcmos_distance": 2.4000000953674316,
            "reference_distance": 120,
            "reference_pixel_size": 0.10419999808073044
        }
    },
    "const_shift": 200
}""")
    return frames


def test_reads_a_recording_laid_out_as_libfreenect_writes_it(tmp_path):
    path = str(tmp_path / "lf")
    frames = _libfreenect_recording(path)
    r = F.FakenectReader(path)
    assert len(r) == 3
    got = list(r.depth_frames())
    for (entry, raw), (ts, want) in zip(got, frames):
        assert entry.timestamp == ts and np.array_equal(raw, want)
    tilts = [s for _, s in r.tilt_states()]
    assert [t.accel_y for t in tilts] == [-820, -819, -818]
    assert tilts[0].tilt_degrees == 2.0
    cal = r.calibration
    assert cal.zero_plane.reference_pixel_size == pytest.approx(0.1042)
    assert cal.const_shift == 200 and cal.reg_info["dydydy_start"] == 19
    assert [e.kind for e in r.entries][:3] == ["d", "r", "a"]


def test_our_recording_is_laid_out_as_libfreenect_reads_it(tmp_path):
    out = tmp_path / "ours"
    with F.FakenectWriter(out, REALISTIC_CALIBRATION) as w:
        w.write_depth(_frame(1), 123, walltime=1700000000.25)
    lines = (out / "INDEX.txt").read_text().splitlines()
    assert lines == ["d-1700000000.250000-123.pgm"]
    data = (out / lines[0]).read_bytes()
    assert data.startswith(b"P5 640 480 65535\n") and len(data) == 17 + 614400
    assert np.array_equal(np.frombuffer(data[17:], "<u2").reshape(480, 640), _frame(1))
    js = json.loads((out / "device.json").read_text())
    assert set(js) == {"reg_info", "const_shift"}
    assert set(js["reg_info"]["zero_plane_info"]) == {
        "dcmos_emitter_distance", "dcmos_rcmos_distance", "reference_distance",
        "reference_pixel_size"}
    assert "dx_center" not in js["reg_info"] and len(js["reg_info"]) == 24 + 2


def test_bad_recordings_say_what_and_where(tmp_path):
    with pytest.raises(InputError, match="INDEX.txt"):
        F.FakenectReader(tmp_path)
    (tmp_path / "INDEX.txt").write_text("d-1.0-5.pgm\nnot a name\n")
    with pytest.raises(InputError) as e:
        F.read_index(tmp_path)
    assert e.value.line == 2 and e.value.path.endswith("INDEX.txt")
    (tmp_path / "INDEX.txt").write_text("d-1.0-5.pgm\n")
    (tmp_path / "d-1.0-5.pgm").write_bytes(b"P5 640 480 65535\n" + bytes(1000))
    with pytest.raises(InputError, match="cut short"):
        list(F.FakenectReader(tmp_path).depth_frames())
    (tmp_path / "d-1.0-5.pgm").write_bytes(b"P5 320 240 255\n" + bytes(76800))
    with pytest.raises(InputError, match="header"):
        list(F.FakenectReader(tmp_path).depth_frames())
    (tmp_path / "d-1.0-5.pgm").write_bytes(b"P5 640 480 65535\n" + b"\xff" * 614400)
    with pytest.raises(InputError, match="above 2047"):
        list(F.FakenectReader(tmp_path).depth_frames())


def test_writer_refuses_to_overwrite(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "keep").write_text("mine")
    with pytest.raises(InputError, match="not empty"):
        F.FakenectWriter(tmp_path / "x")
    assert (tmp_path / "x" / "keep").read_text() == "mine"
