"""The JSON sidecar beside a take: contents, checksum, atomic writing, malformed files."""

import datetime as dt
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap import __version__
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import sidecar
from kiosk_mocap.formats.kinect_xml import TakeWriter, read_take, write_take
from kiosk_mocap.skeleton import Take

SENSOR = {"model": "Kinect for Xbox 360 (1414)", "serial": "A00364A09611050A", "firmware": "2.0.0"}


def make_take(count=12, fps=30.0, meta=None, seed=0):
    rng = np.random.default_rng(seed)
    ticks = np.round(np.arange(count) * 1e7 / fps).astype(np.int64)
    return Take(ticks / 1e7, rng.uniform(-1.5, 1.5, (count, 20, 3)),
                rng.integers(0, 3, (count, 20)), dict(meta or {}))


def test_sidecar_path_is_beside_the_take():
    assert sidecar.sidecar_path("takes/TAKE.xml") == Path("takes/TAKE.json")
    assert sidecar.sidecar_path(Path("/data/walk.2.xml")) == Path("/data/walk.2.json")


def test_write_take_writes_a_complete_sidecar(tmp_path):
    path = tmp_path / "TAKE.xml"
    meta = {"sensor": SENSOR, "gravity": np.array([0.01, -0.99, 0.05]), "source": "walk.csv",
            "importer": "msrc12", "frames_scale": np.float32(0.5), "counts": np.arange(3)}
    take = make_take(12, meta=meta)
    take.times[7:] += 2 / 30      # two frames missing after the 7th
    write_take(take, path)
    record = json.loads((tmp_path / "TAKE.json").read_text())
    assert record["format_version"] == sidecar.FORMAT_VERSION
    assert record["status"] == "complete"
    assert record["frame_count"] == 12
    assert record["duration_s"] == pytest.approx(13 / 30, abs=1e-7)
    assert record["measured_fps"] == pytest.approx(30.0, rel=1e-5)
    assert record["dropped_frames"] == 2
    assert record["sensor"] == SENSOR
    assert record["gravity"] == pytest.approx([0.01, -0.99, 0.05])
    assert record["software"] == {"name": "kiosk-mocap", "version": __version__}
    created = dt.datetime.strptime(record["created"], "%Y-%m-%dT%H:%M:%SZ")
    assert abs(created - dt.datetime.now(dt.timezone.utc).replace(tzinfo=None)) < dt.timedelta(minutes=5)
    data = path.read_bytes()
    assert record["xml_sha256"] == hashlib.sha256(data).hexdigest()
    assert record["xml_bytes"] == len(data)
    # Other metadata travels in "meta", as plain JSON; what has its own field is not repeated.
    assert record["meta"] == {"source": "walk.csv", "importer": "msrc12", "frames_scale": 0.5,
                              "counts": [0, 1, 2]}
    assert sidecar.read_sidecar(path) == record
    assert sidecar.verify(path)


def test_read_take_brings_the_metadata_back(tmp_path):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(meta={"sensor": SENSOR, "gravity": [0.0, -1.0, 0.0], "source": "a.bvh"}), path)
    take = read_take(path)
    assert take.meta["sensor"] == SENSOR
    np.testing.assert_array_equal(take.gravity(), [0.0, -1.0, 0.0])
    assert take.meta["source"] == "a.bvh"
    assert take.meta["start_offset"] == 0.0


def test_a_take_without_sidecar_reads_without_metadata(tmp_path):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(), path)
    (tmp_path / "TAKE.json").unlink()
    assert sidecar.read_sidecar(path) is None
    assert read_take(path).meta == {"start_offset": 0.0}


def test_recorded_drop_count_wins_over_the_time_stamps(tmp_path):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(meta={"dropped_frames": 5}), path)
    assert sidecar.read_sidecar(path)["dropped_frames"] == 5


def test_one_frame_has_no_rate(tmp_path):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(1), path)
    record = sidecar.read_sidecar(path)
    assert record["frame_count"] == 1 and record["measured_fps"] is None
    assert record["duration_s"] == 0.0 and record["dropped_frames"] == 0


def test_verify_notices_a_changed_byte(tmp_path):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(), path)
    data = bytearray(path.read_bytes())
    index = data.index(b"<X>") + 4
    data[index] = ord("7") if data[index] != ord("7") else ord("6")
    path.write_bytes(bytes(data))
    assert not sidecar.verify(path)
    path.write_bytes(bytes(data) + b"\n")
    assert not sidecar.verify(path)


def test_verify_needs_a_finished_sidecar(tmp_path):
    path = tmp_path / "TAKE.xml"
    with pytest.raises(InputError, match="no sidecar"):
        sidecar.verify(path)
    writer = TakeWriter(path)
    with pytest.raises(InputError, match="never finished") as caught:
        sidecar.verify(path)
    assert caught.value.path == str(tmp_path / "TAKE.json")
    writer.close()
    assert sidecar.verify(path)


def test_take_writer_hashes_while_writing(tmp_path):
    path = tmp_path / "LIVE.xml"
    take = make_take(40, meta={"sensor": SENSOR})
    with TakeWriter(path, meta=take.meta) as writer:
        recording = sidecar.read_sidecar(path)
        assert recording["status"] == "recording" and recording["xml_sha256"] is None
        assert recording["sensor"] == SENSOR and recording["frame_count"] == 0
        writer.append_many(take.times[:30], take.positions[:30], take.states[:30])
        for i in range(30, 40):
            writer.append(take.times[i], take.positions[i], take.states[i])
        writer.meta["dropped_frames"] = 1
    record = sidecar.read_sidecar(path)
    assert record["status"] == "complete" and record["frame_count"] == 40
    assert record["dropped_frames"] == 1
    assert record["xml_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert sidecar.verify(path)


def test_sidecar_is_written_atomically(tmp_path, monkeypatch):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(), path)
    before = (tmp_path / "TAKE.json").read_bytes()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(json, "dumps", lambda *a, **k: "{" * 10)
    monkeypatch.setattr("os.fsync", full_disk)
    with pytest.raises(Exception, match="disk is full"):
        sidecar.write_sidecar(path, sidecar.read_sidecar(path))
    assert (tmp_path / "TAKE.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TAKE.json", "TAKE.xml"]


def test_metadata_that_json_cannot_hold_is_refused(tmp_path):
    with pytest.raises(ValueError, match="cannot store a object"):
        write_take(make_take(meta={"thing": object()}), tmp_path / "A.xml")
    with pytest.raises(ValueError, match="NaN or Infinity"):
        write_take(make_take(meta={"height": float("nan")}), tmp_path / "B.xml")
    with pytest.raises(ValueError, match="sensor"):
        write_take(make_take(meta={"sensor": "kinect"}), tmp_path / "C.xml")


def _write_record(tmp_path, change) -> Path:
    path = tmp_path / "TAKE.xml"
    write_take(make_take(), path)
    record = sidecar.read_sidecar(path)
    change(record)
    (tmp_path / "TAKE.json").write_text(json.dumps(record, indent=2))
    return path


@pytest.mark.parametrize("change, problem", [
    (lambda r: r.pop("frame_count"), '"frame_count"'),
    (lambda r: r.update(frame_count=-1), '"frame_count"'),
    (lambda r: r.update(frame_count="12"), '"frame_count"'),
    (lambda r: r.update(frame_count=True), '"frame_count"'),
    (lambda r: r.update(duration_s="long"), '"duration_s"'),
    (lambda r: r.update(measured_fps=0), '"measured_fps"'),
    (lambda r: r.update(dropped_frames=1.5), '"dropped_frames"'),
    (lambda r: r.update(sensor=[1, 2]), '"sensor"'),
    (lambda r: r.update(gravity=[0, 1]), '"gravity"'),
    (lambda r: r.update(software="kiosk-mocap"), '"software"'),
    (lambda r: r.update(created=None), '"created"'),
    (lambda r: r.update(xml_sha256="abc"), '"xml_sha256"'),
    (lambda r: r.update(xml_sha256=None), 'complete take needs "xml_sha256"'),
    (lambda r: r.update(xml_bytes=-5), '"xml_bytes"'),
    (lambda r: r.update(meta=None), '"meta"'),
    (lambda r: r.update(status="done"), '"status"'),
    (lambda r: r.update(format="something else"), '"format"'),
    (lambda r: r.update(format_version=0), '"format_version"'),
])
def test_malformed_fields_are_named(tmp_path, change, problem):
    path = _write_record(tmp_path, change)
    with pytest.raises(InputError, match="malformed sidecar") as caught:
        sidecar.read_sidecar(path)
    assert problem in caught.value.message
    assert caught.value.path == str(tmp_path / "TAKE.json")
    assert "repair" in caught.value.hint
    with pytest.raises(InputError, match="malformed sidecar"):
        read_take(path)


def test_newer_format_asks_for_an_update(tmp_path):
    path = _write_record(tmp_path, lambda r: r.update(format_version=sidecar.FORMAT_VERSION + 1))
    with pytest.raises(InputError, match="format version 2") as caught:
        sidecar.read_sidecar(path)
    assert "update kiosk-mocap" in caught.value.hint


@pytest.mark.parametrize("text, line, problem", [
    ('{\n  "format": "kiosk-mocap take sidecar",\n  "frame_count": 3,,\n}\n', 3, "not valid JSON"),
    ('{"frame_count": NaN}', 1, "not valid JSON"),
    ("", 1, "not valid JSON"),
    ("[1, 2]", None, "JSON object"),
])
def test_broken_json_is_reported_with_its_line(tmp_path, text, line, problem):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(), path)
    (tmp_path / "TAKE.json").write_text(text)
    with pytest.raises(InputError, match=problem) as caught:
        sidecar.read_sidecar(path)
    assert caught.value.line == line
    assert caught.value.exit_code == 2


def test_binary_sidecar_is_reported(tmp_path):
    path = tmp_path / "TAKE.xml"
    write_take(make_take(), path)
    (tmp_path / "TAKE.json").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="not UTF-8"):
        sidecar.read_sidecar(path)
