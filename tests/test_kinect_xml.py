"""The thesis take XML: streaming reader, writer layout, round trips, every error, untrusted input."""

import hashlib
import http.server
import io
import os
import re
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree
from lxml.builder import E

from kiosk_mocap import cli
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import kinect_xml as kx
from kiosk_mocap.formats import sidecar
from kiosk_mocap.skeleton import JOINT_NAMES, Take
from realdata import DATA

THESIS = DATA / "thesis_appendix_a.xml"
XSI = "http://www.w3.org/2001/XMLSchema-instance"
XSD = "http://www.w3.org/2001/XMLSchema"

# The thesis frame as typed in the appendix: joint -> (state, X, Y, Z text).
THESIS_JOINTS = {
    "HipCenter": ("Tracked", "-0.000794850464", "0.008711346", "1.22558486"),
    "Head": ("Inferred", "0.0281315371", "0.561480343", "1.3244195"),
    "FootRight": ("Inferred", "0.173080936", "-0.649708748", "1.08690667"),
}


def make_take(count=3, seed=0, fps=30.0, meta=None) -> Take:
    """Times on whole ticks, positions already float32, so a round trip can be exact."""
    rng = np.random.default_rng(seed)
    ticks = np.round(np.arange(count) * 1e7 / fps).astype(np.int64)
    positions = rng.uniform(-2.0, 2.0, (count, 20, 3)).astype(np.float32).astype(np.float64)
    return Take(ticks / 1e7, positions, rng.integers(0, 3, (count, 20)), dict(meta or {}))


def take_text(tmp_path, take=None, name="GEN.xml") -> str:
    path = tmp_path / name
    kx.write_take(take if take is not None else make_take(), path)
    text = path.read_text()
    path.unlink()
    sidecar.sidecar_path(path).unlink()
    return text


def save(tmp_path, text, name="T.xml") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


def line_at(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def frame_span(text: str, number: int) -> tuple[int, int]:
    start = -1
    for _ in range(number):
        start = text.index("<SkeletonFrameHistory>", start + 1)
    return start, text.index("</SkeletonFrameHistory>", start) + len("</SkeletonFrameHistory>")


def joint_span(text: str, number: int, joint: str) -> tuple[int, int]:
    start, end = frame_span(text, number)
    at = text.index(f"<JointID>{joint}</JointID>", start, end)
    begin = text.rindex("<SerializableJoint>", start, at)
    return begin, text.index("</SerializableJoint>", at) + len("</SerializableJoint>")


def edit(text: str, number: int, joint: str | None, old: str, new: str) -> tuple[str, int]:
    """Replace the first `old` inside frame `number` (and joint); the edited text and the line."""
    start, end = joint_span(text, number, joint) if joint else frame_span(text, number)
    at = text.index(old, start, end)
    return text[:at] + new + text[at + len(old):], line_at(text, at)


def set_leaf(text: str, number: int, joint: str | None, tag: str, value: str) -> tuple[str, int]:
    """Give the first <tag> of frame `number` (and joint) the text `value`; the text and the line."""
    start, end = joint_span(text, number, joint) if joint else frame_span(text, number)
    at = text.index(f"<{tag}>", start, end)
    close = text.index(f"</{tag}>", at)
    return text[:at] + f"<{tag}>{value}" + text[close:], line_at(text, at)


def read_error(path, **kwargs) -> InputError:
    with pytest.raises(InputError) as caught:
        kx.read_take(path, **kwargs)
    assert caught.value.path == str(path)
    assert caught.value.exit_code == 2
    return caught.value


def chunks_error(path, chunk_frames) -> InputError:
    with pytest.raises(InputError) as caught:
        list(kx.iter_chunks(path, chunk_frames=chunk_frames))
    assert caught.value.path == str(path)
    assert caught.value.exit_code == 2
    return caught.value


# ------------------------------------------------------------------------------------------
# The thesis example and the layout.

def test_reads_the_thesis_example_as_typed():
    take = kx.read_take(THESIS)
    assert len(take) == 1
    np.testing.assert_array_equal(take.times, [0.0])
    assert take.meta["start_offset"] == 0.0446657
    for joint, (state, *coordinates) in THESIS_JOINTS.items():
        index = JOINT_NAMES.index(joint)
        # System.Single: the value is the float32 nearest to the text.
        assert take.positions[0, index].tolist() == [float(np.float32(c)) for c in coordinates]
        assert take.states[0, index] == {"Tracked": 2, "Inferred": 1}[state]
    assert take.states[0].tolist().count(1) == THESIS.read_text().count("Inferred") == 5


def test_thesis_example_round_trips_value_exact(tmp_path):
    take = kx.read_take(THESIS)
    out = tmp_path / "again.xml"
    kx.write_take(take, out)
    again = kx.read_take(out)
    np.testing.assert_array_equal(again.positions, take.positions)
    np.testing.assert_array_equal(again.states, take.states)
    assert again.times.tolist() == take.times.tolist()
    assert again.meta["start_offset"] == take.meta["start_offset"]
    # Line for line the thesis file, except that numbers take their shortest float32 form.
    written = out.read_text().splitlines()
    original = THESIS.read_text().splitlines()
    assert len(written) == len(original)
    for mine, theirs in zip(written, original):
        number = re.fullmatch(r"(\s*<[XYZ]>)(.*)(</[XYZ]>)", theirs)
        if number:
            assert mine.startswith(number[1]) and mine.endswith(number[3])
            assert np.float32(mine[len(number[1]):-len(number[3])]) == np.float32(number[2])
        else:
            assert mine == theirs
    assert out.read_text().endswith("</ArrayOfSkeletonFrameHistory>\n")


def shortest_float32_text(value: np.float32) -> str:
    """Shortest digits that read back as the same float32, found by trying 1 to 9 digits."""
    for digits in range(1, 10):
        text = f"{float(value):.{digits}g}"
        if np.float32(text) == value:
            return text
    raise AssertionError(value)


def test_layout_matches_an_independent_serialisation(tmp_path):
    rng = np.random.default_rng(7)
    count = 4
    # Magnitudes in [0.001, 2) print positionally both ways, so the texts must agree exactly.
    magnitudes = rng.uniform(0.001, 2.0, (count, 20, 3)).astype(np.float32)
    positions = np.where(rng.random((count, 20, 3)) < 0.5, -magnitudes, magnitudes)
    states = rng.integers(0, 3, (count, 20))
    ticks = np.array([446_657, 779_990, 1_113_323, 864_000_000_000 + 5])      # the last past a day
    take = Take(ticks / 1e7 - 0.0446657, positions.astype(np.float64), states,
                {"start_offset": 0.0446657})
    path = tmp_path / "layout.xml"
    kx.write_take(take, path)

    names = ("NotTracked", "Inferred", "Tracked")
    keytimes = ["00:00:00.0446657", "00:00:00.0779990", "00:00:00.1113323", "1.00:00:00.0000005"]
    root = etree.Element("ArrayOfSkeletonFrameHistory", nsmap={"xsi": XSI, "xsd": XSD})
    root.extend([
        E.SkeletonFrameHistory(
            E.KeyTime(keytimes[f]),
            E.Joints(*[
                E.SerializableJoint(
                    E.JointID(joint), E.TrackingState(names[states[f, j]]),
                    E.Position(*[getattr(E, axis)(shortest_float32_text(positions[f, j, a]))
                                 for a, axis in enumerate("XYZ")]))
                for j, joint in enumerate(JOINT_NAMES)]))
        for f in range(count)])
    etree.indent(root, space="  ")
    expected = etree.tostring(root, method="c14n")
    written = path.read_bytes()
    assert etree.tostring(etree.fromstring(written), method="c14n") == expected
    first, second = written.split(b"\n")[:2]
    assert first == b'<?xml version="1.0"?>'
    assert second == (b'<ArrayOfSkeletonFrameHistory xmlns:xsi="http://www.w3.org/2001/XMLSchema-'
                      b'instance" xmlns:xsd="http://www.w3.org/2001/XMLSchema">')
    assert written.endswith(b"  </SkeletonFrameHistory>\n</ArrayOfSkeletonFrameHistory>\n")


# ------------------------------------------------------------------------------------------
# Round trips.

float32s = st.floats(width=32, allow_nan=False, allow_infinity=False)


@st.composite
def takes(draw):
    count = draw(st.integers(1, 8))
    # Random bit patterns cover every float32 magnitude (subnormals, the largest values);
    # hypothesis adds its own edge cases on top. Few draws keep its buffer small.
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    bits = rng.integers(0, 2**32, size=(count, 20, 3), dtype=np.uint64).astype(np.uint32)
    positions = bits.view(np.float32)
    positions = np.where(np.isfinite(positions), positions, np.float32(1.5))
    specials = draw(st.lists(float32s, max_size=12))
    positions.flat[:len(specials)] = specials
    states = rng.integers(0, 3, (count, 20))
    steps = draw(st.lists(st.integers(0, 10**8), min_size=count - 1, max_size=count - 1))
    start = draw(st.integers(0, 3 * 864_000_000_000))          # up to three days in
    ticks = start + np.cumsum([0] + steps)
    return ticks, positions, states


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(takes())
def test_generated_takes_round_trip_exactly(drawn):
    ticks, positions, states = drawn
    take = Take((ticks - ticks[0]) / 1e7, positions.astype(np.float64), states,
                {"start_offset": ticks[0] / 1e7, "source": "hypothesis"})
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "take.xml"
        kx.write_take(take, path)
        back = kx.read_take(path)
    # Positions exact at the precision written (float32), signs of zero included.
    assert np.array_equal(back.positions, positions.astype(np.float64))
    assert np.array_equal(np.signbit(back.positions), np.signbit(positions))
    np.testing.assert_array_equal(back.states, states)
    # Times exact to the 100 ns tick, the start offset too.
    assert np.round(back.times * 1e7).astype(np.int64).tolist() == (ticks - ticks[0]).tolist()
    assert round(back.meta["start_offset"] * 1e7) == ticks[0]
    assert back.meta["source"] == "hypothesis"


def test_positions_are_rounded_to_float32_once(tmp_path):
    values = np.array([0.1, 1 / 3, -2.5e-7, 1e-45, 3.4028234e38, -0.0, 12345.678, 1e-5])
    positions = np.zeros((1, 20, 3))
    positions[0, :len(values) // 3 + 1].flat[:len(values)] = values
    take = Take([0.0], positions, np.full((1, 20), 2))
    kx.write_take(take, tmp_path / "a.xml")
    back = kx.read_take(tmp_path / "a.xml")
    np.testing.assert_array_equal(back.positions, positions.astype(np.float32).astype(np.float64))
    kx.write_take(back, tmp_path / "b.xml")
    assert (tmp_path / "a.xml").read_bytes() == (tmp_path / "b.xml").read_bytes()


def test_times_between_ticks_round_to_the_nearest_tick(tmp_path):
    take = Take(np.arange(5) / 30.0, np.zeros((5, 20, 3)), np.full((5, 20), 2))
    kx.write_take(take, tmp_path / "t.xml")
    back = kx.read_take(tmp_path / "t.xml")
    assert np.abs(back.times - take.times).max() <= 0.5e-7
    assert "<KeyTime>00:00:00.0333333</KeyTime>" in (tmp_path / "t.xml").read_text()


# ------------------------------------------------------------------------------------------
# The writer.

def test_take_writer_writes_the_same_bytes_as_write_take(tmp_path):
    take = make_take(25, meta={"start_offset": 12.5})
    kx.write_take(take, tmp_path / "whole.xml")
    with kx.TakeWriter(tmp_path / "live.xml", meta=take.meta) as writer:
        writer.append_many(take.times[:10], take.positions[:10], take.states[:10])
        writer.flush()
        for i in range(10, 25):
            writer.append(take.times[i], take.positions[i], take.states[i])
        writer.flush(fsync=True)
        assert writer.frame_count == 25
        assert not (tmp_path / "live.xml").read_text().endswith("</ArrayOfSkeletonFrameHistory>\n")
    assert (tmp_path / "live.xml").read_bytes() == (tmp_path / "whole.xml").read_bytes()
    assert "<KeyTime>00:00:12.5000000</KeyTime>" in (tmp_path / "live.xml").read_text()
    back = kx.read_take(tmp_path / "live.xml")
    assert back.meta["start_offset"] == 12.5
    np.testing.assert_array_equal(back.positions, take.positions)


def test_take_writer_refuses_to_overwrite(tmp_path):
    path = save(tmp_path, "precious")
    with pytest.raises(InputError, match="already exists"):
        kx.TakeWriter(path)
    assert path.read_text() == "precious"
    assert not sidecar.sidecar_path(path).exists()
    with kx.TakeWriter(path, overwrite=True) as writer:
        writer.append(0.0, np.zeros((20, 3)), np.zeros(20))
    assert len(kx.read_take(path)) == 1
    with pytest.raises(InputError, match="does not exist"):
        kx.TakeWriter(tmp_path / "no" / "such" / "folder.xml")


def test_take_writer_keeps_the_file_valid_when_recording_stops_on_an_error(tmp_path):
    path = tmp_path / "stopped.xml"
    with pytest.raises(RuntimeError):
        with kx.TakeWriter(path) as writer:
            writer.append(0.0, np.zeros((20, 3)), np.full(20, 2))
            writer.append(0.5, np.ones((20, 3)), np.full(20, 2))
            with pytest.raises(ValueError, match="backwards"):
                writer.append(0.25, np.ones((20, 3)), np.full(20, 2))
            raise RuntimeError("sensor unplugged")
    take = kx.read_take(path)
    np.testing.assert_array_equal(take.times, [0.0, 0.5])
    with pytest.raises(ValueError, match="closed"):
        writer.append(1.0, np.zeros((20, 3)), np.zeros(20))


def test_untracked_joints_may_hold_nan(tmp_path):
    positions = np.full((1, 20, 3), 0.25)
    states = np.full((1, 20), 2)
    positions[0, 3] = np.nan
    states[0, 3] = 0
    kx.write_take(Take([0.0], positions, states), tmp_path / "a.xml")
    assert kx.read_take(tmp_path / "a.xml").positions[0, 3].tolist() == [0.0, 0.0, 0.0]
    states[0, 3] = 1
    with pytest.raises(ValueError, match="frame 0: joint Head is not finite"):
        kx.write_take(Take([0.0], positions, states), tmp_path / "b.xml")
    positions[0, 3] = 1e39                      # finite in float64, not in float32
    with pytest.raises(ValueError, match="not finite in 32-bit"):
        kx.write_take(Take([0.0], positions, states), tmp_path / "b.xml")
    assert not (tmp_path / "b.xml").exists()


@pytest.mark.parametrize("times, positions, states, problem", [
    ([0.0, 1.0], np.zeros((2, 20, 3)), np.full((2, 20), 3), "tracking states must be"),
    ([0.0, 1.0], np.zeros((2, 20, 3)), np.full((2, 20), 1.5), "tracking states must be"),
    ([0.0, 1.0], np.zeros((2, 19, 3)), np.full((2, 20), 2), r"positions must be \(2, 20, 3\)"),
    ([0.0, 1.0], np.zeros((2, 20, 3)), np.full((2, 19), 2), r"states must be \(2, 20\)"),
    ([1.0, 0.0], np.zeros((2, 20, 3)), np.full((2, 20), 2), "backwards at frame 1"),
    ([0.0, np.inf], np.zeros((2, 20, 3)), np.full((2, 20), 2), "finite"),
])
def test_writer_refuses_bad_frames(tmp_path, times, positions, states, problem):
    with kx.TakeWriter(tmp_path / "w.xml") as writer:
        with pytest.raises(ValueError, match=problem):
            writer.append_many(times, positions, states)
    assert list(kx.iter_chunks(tmp_path / "w.xml")) == []


def test_write_take_needs_frames(tmp_path):
    with pytest.raises(ValueError, match="at least one frame"):
        kx.write_take(Take(np.zeros(0), np.zeros((0, 20, 3)), np.zeros((0, 20))), tmp_path / "e.xml")


def test_write_take_is_atomic(tmp_path, monkeypatch):
    path = save(tmp_path, "old contents")
    calls = []

    def encode_then_fail(*args):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("disk went away")
        return original(*args)
    original = kx.write._encode
    monkeypatch.setattr(kx.write, "_encode", encode_then_fail)
    monkeypatch.setattr(kx.write, "_WRITE_CHUNK", 4)
    with pytest.raises(OSError, match="disk went away"):
        kx.write_take(make_take(10), path)
    assert path.read_text() == "old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["T.xml"]


# ------------------------------------------------------------------------------------------
# Accepted variations.

def test_any_layout_of_whitespace(tmp_path):
    take = make_take(4)
    text = take_text(tmp_path, take)
    one_line = re.sub(r">\s+<", "><", text)
    assert one_line.count("\n") == 1            # only the one after the XML declaration
    variants = {
        "one_line": one_line.replace('?>\n', '?>'),
        "tabs_crlf": text.replace("  ", "\t").replace("\n", "\r\n"),
        "spread": re.sub(r">\s*<", ">\n\n    \n<", text),
        "values_padded": re.sub(r"<([XYZ])>([^<]*)</", r"<\1>\n   \2 \n</", text),
    }
    for name, variant in variants.items():
        back = kx.read_take(save(tmp_path, variant, f"{name}.xml"))
        np.testing.assert_array_equal(back.positions, take.positions, err_msg=name)
        np.testing.assert_array_equal(back.states, take.states, err_msg=name)
        np.testing.assert_array_equal(back.times, take.times, err_msg=name)


def test_tracking_state_spellings(tmp_path):
    take = make_take(2)
    text = take_text(tmp_path, take)
    for spelling in ("Not tracked", "not tracked", "NOT_TRACKED", " NotTracked ", "nottracked",
                     "Not-Tracked"):
        changed = re.sub(r"<TrackingState>[^<]*</TrackingState>",
                         f"<TrackingState>{spelling}</TrackingState>", text, count=3)
        back = kx.read_take(save(tmp_path, changed))
        assert back.states[0, :3].tolist() == [0, 0, 0], spelling
    changed = text.replace("<TrackingState>Tracked<", "<TrackingState> tracked <")
    np.testing.assert_array_equal(kx.read_take(save(tmp_path, changed)).states, take.states)


def test_joints_in_any_order_are_mapped_by_id(tmp_path):
    take = make_take(3)
    text = take_text(tmp_path, take)
    start, end = frame_span(text, 2)
    frame = text[start:end]
    blocks = re.findall(r"      <SerializableJoint>.*?</SerializableJoint>\n", frame, flags=re.S)
    assert len(blocks) == 20
    shuffled = blocks[::-1]
    shuffled[3], shuffled[11] = shuffled[11], shuffled[3]
    frame = frame.replace("".join(blocks), "".join(shuffled))
    back = kx.read_take(save(tmp_path, text[:start] + frame + text[end:]))
    np.testing.assert_array_equal(back.positions, take.positions)
    np.testing.assert_array_equal(back.states, take.states)


def test_keytime_variants(tmp_path):
    text = take_text(tmp_path, make_take(3))
    text = text.replace("<KeyTime>00:00:00.0000000", "<KeyTime>1.02:03:04.5")
    text = text.replace("<KeyTime>00:00:00.0333333", "<KeyTime> 1.02:03:04.6 ")
    text = text.replace("<KeyTime>00:00:00.0666667", "<KeyTime>1.02:03:04.6")   # equal times are fine
    take = kx.read_take(save(tmp_path, text))
    assert take.meta["start_offset"] == 86400 + 7384.5
    np.testing.assert_allclose(take.times, [0.0, 0.1, 0.1], atol=1e-12)


def test_comments_processing_instructions_and_cdata(tmp_path):
    take = make_take(2)
    text = take_text(tmp_path, take)
    text = text.replace("<Joints>", "<Joints><!-- twenty joints --><?render fast?>", 1)
    x = re.search(r"<X>([^<]*)</X>", text)
    value = x[1]
    text = text[:x.start()] + f"<X>{value[:2]}<!-- split -->{value[2:]}</X>" + text[x.end():]
    text = text.replace("<TrackingState>", "<TrackingState><![CDATA[", 1).replace(
        "</TrackingState>", "]]></TrackingState>", 1)
    text = text.replace("<ArrayOfSkeletonFrameHistory", "<!-- recorded at the kiosk -->\n"
                        "<ArrayOfSkeletonFrameHistory", 1)
    back = kx.read_take(save(tmp_path, text))
    np.testing.assert_array_equal(back.positions, take.positions)
    np.testing.assert_array_equal(back.states, take.states)


def test_root_namespace_declarations_do_not_matter(tmp_path):
    take = make_take(2)
    text = take_text(tmp_path, take)
    root_line = text.split("\n")[1]
    for root in ("<ArrayOfSkeletonFrameHistory>",
                 f'<ArrayOfSkeletonFrameHistory xmlns:xsd="{XSD}" xmlns:xsi="{XSI}" '
                 'xmlns:kiosk="urn:kiosk-mocap" kiosk:version="0.1">'):
        back = kx.read_take(save(tmp_path, text.replace(root_line, root)))
        np.testing.assert_array_equal(back.positions, take.positions)


def test_canonical_frames_take_the_fast_path(tmp_path, monkeypatch):
    def no_slow_path(*args):
        raise AssertionError("a canonical frame went through the exact check")
    monkeypatch.setattr(kx.stream, "_exact_frame", no_slow_path)
    assert len(kx.read_take(THESIS)) == 1
    path = tmp_path / "gen.xml"
    kx.write_take(make_take(50), path)
    assert len(kx.read_take(path)) == 50
    text = path.read_text()
    for variant in (re.sub(r">\s+<", "><", text),                            # one line
                    re.sub(r"<(JointID|KeyTime|X)>([^<]*)<", r"<\1> \2\n<", text),  # padded values
                    text.replace(">NotTracked<", ">Not tracked<")):
        assert len(kx.read_take(save(tmp_path, variant))) == 50


def test_iter_chunks_streams_in_order(tmp_path):
    take = make_take(20, meta={"start_offset": 3.0})
    path = tmp_path / "c.xml"
    kx.write_take(take, path)
    chunks = list(kx.iter_chunks(path, chunk_frames=7))
    assert [len(times) for times, _, _ in chunks] == [7, 7, 6]
    times = np.concatenate([c[0] for c in chunks])
    np.testing.assert_array_equal(times, take.times)       # from the first frame, as in a Take
    positions = np.concatenate([c[1] for c in chunks])
    assert positions.dtype == np.float64 and positions.shape == (20, 20, 3)
    np.testing.assert_array_equal(positions, take.positions)
    states = np.concatenate([c[2] for c in chunks])
    assert states.dtype == np.uint8
    np.testing.assert_array_equal(states, take.states)
    with pytest.raises(ValueError, match="chunk_frames"):
        list(kx.iter_chunks(path, chunk_frames=0))


def test_reading_does_not_load_the_whole_file(tmp_path):
    path = tmp_path / "long.xml"
    kx.write_take(make_take(400), path)

    class CountingReader(io.FileIO):
        consumed = 0

        def read(self, size=-1):
            data = super().read(size)
            CountingReader.consumed += len(data)
            return data
    with CountingReader(path) as source:
        frames = kx.stream._read_frames(source, str(path), 8, lambda: str(path))
        first = next(frames)
        assert len(first[0]) == 8
        assert CountingReader.consumed < path.stat().st_size / 10
        frames.close()


MEMORY_PROBE = """
import sys
from kiosk_mocap.formats.kinect_xml import iter_chunks

def resident_kib():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))

before = resident_kib()
frames, peak = 0, before
for times, _, _ in iter_chunks(sys.argv[1], chunk_frames=256):
    frames += len(times)
    peak = max(peak, resident_kib())
print(frames, peak - before)
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads the RSS from /proc")
def test_memory_stays_flat_however_long_the_take(tmp_path):
    growth = {}
    for count in (500, 4000):
        path = tmp_path / f"take{count}.xml"
        kx.write_take(make_take(count), path)
        result = subprocess.run([sys.executable, "-c", MEMORY_PROBE, str(path)], check=True,
                                capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parents[1])
        frames, growth[count] = map(int, result.stdout.split())
        assert frames == count
    # 3500 more frames are 18 MB more XML, and well over 100 MB of tree if it were kept.
    assert growth[4000] - growth[500] < 8_000, growth


# ------------------------------------------------------------------------------------------
# Errors: each names the file, the line and what is wrong.

@pytest.fixture
def generated(tmp_path):
    return take_text(tmp_path, make_take(3))


def test_missing_joint(tmp_path, generated):
    start, end = joint_span(generated, 2, "Head")
    text = generated[:start] + generated[end + 1:]
    error = read_error(save(tmp_path, text))
    assert "frame 2: missing joint Head" in error.message
    assert error.line == line_at(text, text.index("<Joints>", frame_span(text, 2)[0]))


def test_missing_joints_are_all_named(tmp_path, generated):
    text = generated
    for joint in ("Head", "HandLeft"):
        start, end = joint_span(text, 1, joint)
        text = text[:start] + text[end + 1:]
    assert "missing joints Head, HandLeft" in read_error(save(tmp_path, text)).message


def test_duplicated_joint(tmp_path, generated):
    text, line = edit(generated, 2, "Spine", "<JointID>Spine", "<JointID>HipCenter")
    error = read_error(save(tmp_path, text))
    first = line_at(text, text.index("<JointID>HipCenter", frame_span(text, 2)[0]))
    assert f"frame 2: joint HipCenter appears twice (the first at line {first})" in error.message
    assert error.line == line


def test_unknown_joint_name(tmp_path, generated):
    text, line = edit(generated, 3, "Spine", "<JointID>Spine", "<JointID>Spline")
    error = read_error(save(tmp_path, text))
    assert "frame 3: unknown joint name 'Spline'" in error.message and error.line == line
    assert "HipCenter" in error.hint


@pytest.mark.parametrize("value, problem", [
    ("abc", "is not a number"),
    ("1,5", "is not a number"),
    ("1_0", "is not a number"),
    ("\u0661\u0662", "is not a number"),
    ("NaN", "is not a finite number"),
    ("Infinity", "is not a finite number"),
    ("-INF", "is not a finite number"),
    ("1e39", "is too large for a 32-bit float"),
])
@pytest.mark.parametrize("chunk_frames", [1, 2048])
def test_bad_coordinate(tmp_path, generated, value, problem, chunk_frames):
    text, line = set_leaf(generated, 2, "ElbowLeft", "Y", value)
    path = save(tmp_path, text)
    error = chunks_error(path, chunk_frames)
    assert f"frame 2: joint ElbowLeft: Y '{value}' {problem}" in error.message
    assert (error.path, error.line) == (str(path), line)


def test_bad_coordinate_in_a_frame_that_takes_the_exact_path(tmp_path, generated):
    text, _ = set_leaf(generated, 2, "Head", "TrackingState", "Not tracked")
    text, line = set_leaf(text, 2, "Head", "Z", "12..5")
    error = read_error(save(tmp_path, text))
    assert "frame 2: joint Head: Z '12..5' is not a number" in error.message
    assert error.line == line


@pytest.mark.parametrize("element", ["<X></X>", "<X/>", "<X>  </X>"])
def test_empty_coordinate(tmp_path, generated, element):
    start, end = joint_span(generated, 1, "KneeRight")
    at = generated.index("<X>", start)
    text = generated[:at] + element + generated[generated.index("</X>", at) + 4:]
    error = read_error(save(tmp_path, text))
    assert "frame 1: joint KneeRight: X '' is empty" in error.message
    assert error.line == line_at(text, at)


def test_unknown_tracking_state(tmp_path, generated):
    text, line = set_leaf(generated, 3, "FootLeft", "TrackingState", "Trackd")
    error = read_error(save(tmp_path, text))
    assert "frame 3: joint FootLeft: unknown tracking state 'Trackd'" in error.message
    assert error.line == line and "NotTracked" in error.hint


def test_missing_keytime(tmp_path, generated):
    start, _ = frame_span(generated, 2)
    at = generated.index("    <KeyTime>", start)
    text = generated[:at] + generated[generated.index("\n", at) + 1:]
    error = read_error(save(tmp_path, text))
    assert "frame 2: the frame has no <KeyTime>" in error.message
    assert error.line == line_at(text, start)


def test_missing_position(tmp_path, generated):
    start, end = joint_span(generated, 2, "Head")
    block = generated[start:end]
    cut = re.sub(r"\s*<Position>.*</Position>", "", block, flags=re.S)
    text = generated[:start] + cut + generated[end:]
    error = read_error(save(tmp_path, text))
    assert "frame 2: joint Head has no <Position>" in error.message
    assert error.line == line_at(text, start)


@pytest.mark.parametrize("axis", "XYZ")
def test_missing_coordinate(tmp_path, generated, axis):
    start, end = joint_span(generated, 1, "WristRight")
    at = generated.index(f"          <{axis}>", start)
    text = generated[:at] + generated[generated.index("\n", at) + 1:]
    error = read_error(save(tmp_path, text))
    assert f"frame 1: the Position of joint WristRight has no <{axis}>" in error.message
    assert error.line == line_at(text, text.index("<Position>", start))


def test_missing_coordinate_with_another_doubled_cannot_misalign(tmp_path, generated):
    # Head loses its X and ShoulderCenter gains a second one: the counts still add up.
    start, end = joint_span(generated, 1, "Head")
    at = generated.index("          <X>", start)
    text = generated[:at] + generated[generated.index("\n", at) + 1:]
    text, line = edit(text, 1, "ShoulderCenter", "          <Y>", "          <X>0.5</X>\n          <Y>")
    error = read_error(save(tmp_path, text))
    assert "<Position> has two <X> elements" in error.message
    assert error.line == line


def test_coordinates_in_another_order_are_mapped_by_name(tmp_path, generated):
    start, end = joint_span(generated, 1, "Head")
    block = generated[start:end]
    swapped = re.sub(r"(<X>[^<]*</X>)(\s*)(<Y>[^<]*</Y>)", r"\3\2\1", block)
    text = generated[:start] + swapped + generated[end:]
    take = kx.read_take(save(tmp_path, text))       # mapped by name, not by position
    original = kx.read_take(save(tmp_path, generated, "orig.xml"))
    np.testing.assert_array_equal(take.positions, original.positions)


@pytest.mark.parametrize("keytime, problem", [
    ("00:61:00.0000000", "minutes must be 00-59"),
    ("25:00:00.0000000", "hours must be 00-23"),
    ("yesterday", "not a TimeSpan"),
    ("", "the time is empty"),
])
@pytest.mark.parametrize("chunk_frames", [1, 2048])
def test_bad_keytime(tmp_path, generated, keytime, problem, chunk_frames):
    text, line = set_leaf(generated, 3, None, "KeyTime", keytime)
    error = chunks_error(save(tmp_path, text), chunk_frames)
    assert "frame 3: bad KeyTime" in error.message and problem in error.message
    assert error.line == line


@pytest.mark.parametrize("chunk_frames", [1, 2, 2048])
def test_keytime_going_backwards(tmp_path, generated, chunk_frames):
    text, line = edit(generated, 3, None, "00:00:00.0666667", "00:00:00.0333332")
    error = chunks_error(save(tmp_path, text), chunk_frames)
    before = line_at(text, text.index("<KeyTime>", frame_span(text, 2)[0]))
    assert ("frame 3: KeyTime 00:00:00.0333332 is earlier than the frame before it "
            f"(00:00:00.0333333, line {before})") in error.message
    assert error.line == line


def test_unexpected_and_doubled_elements(tmp_path, generated):
    text, line = edit(generated, 2, None, "<Joints>", "<Comment>hi</Comment>\n    <Joints>")
    error = read_error(save(tmp_path, text))
    assert ("frame 2: <Comment> is not allowed inside <SkeletonFrameHistory> (expected <KeyTime>, "
            "<Joints>)") in error.message
    assert error.line == line
    text, line = edit(generated, 2, None, "    <Joints>", "    <KeyTime>00:00:01</KeyTime>\n    <Joints>")
    error = read_error(save(tmp_path, text))
    assert "<SkeletonFrameHistory> has two <KeyTime> elements" in error.message
    assert error.line == line
    text, line = edit(generated, 1, "Spine", "<X>", "<X><b>1</b>")
    error = read_error(save(tmp_path, text))
    assert "<X> must hold only text, not <b>" in error.message and error.line == line


def test_frame_in_the_wrong_place(tmp_path, generated):
    start, end = frame_span(generated, 1)
    frame = generated[start:end]
    text, line = edit(generated, 2, None, "<Joints>", "<Joints>" + frame)
    error = read_error(save(tmp_path, text))
    assert "must be directly inside <ArrayOfSkeletonFrameHistory>, not inside <Joints>" in error.message
    assert error.line == line


def test_malformed_xml_reports_lxml_message_and_line(tmp_path, generated):
    text, line = edit(generated, 2, "Head", "</Y>", "</Q>")
    error = read_error(save(tmp_path, text))
    assert error.message.startswith("malformed XML: Opening and ending tag mismatch: Y")
    assert error.line == line and error.hint is None


def test_cut_off_take_points_to_repair(tmp_path, generated):
    text = generated[:frame_span(generated, 3)[0] + 500]
    error = read_error(save(tmp_path, text))
    assert error.message.startswith("malformed XML:") and "kiosk-mocap repair" in error.hint


@pytest.mark.parametrize("content, problem, line", [
    (b"", "the file is empty", None),
    (b"  \n\t\n", "the file is empty", None),
    (b'<?xml version="1.0"?>\n<!-- nothing -->\n', "holds no XML element", None),
    (b'<?xml version="1.0"?>\n<Frames>\n</Frames>\n', "the root element is <Frames>", 2),
    (b'<?xml version="1.0"?>\n\n<ArrayOfSkeletonFrame/>', "root element is <ArrayOfSkeletonFrame>", 3),
    (b"hello, world\n", "malformed XML: Start tag expected", 1),
    (b'{"frames": []}', "malformed XML", 1),
])
def test_not_a_take(tmp_path, content, problem, line):
    error = read_error(save(tmp_path, content))
    assert problem in error.message and error.line == line


def test_namespaced_root_is_not_a_take(tmp_path, generated):
    text = generated.replace("<ArrayOfSkeletonFrameHistory ", '<ArrayOfSkeletonFrameHistory xmlns="urn:x" ')
    error = read_error(save(tmp_path, text))
    assert "root element is <{urn:x}ArrayOfSkeletonFrameHistory>" in error.message
    assert "namespace" in error.hint and error.line == 2


def test_missing_file_and_folder(tmp_path):
    error = read_error(tmp_path / "nope.xml")
    assert error.message == "no such file"
    (tmp_path / "dir.xml").mkdir()
    assert "folder" in read_error(tmp_path / "dir.xml").message


@pytest.mark.parametrize("empty", [
    f'<?xml version="1.0"?>\n<ArrayOfSkeletonFrameHistory xmlns:xsi="{XSI}" xmlns:xsd="{XSD}" />\n',
    '<ArrayOfSkeletonFrameHistory>\n</ArrayOfSkeletonFrameHistory>\n',
])
def test_an_empty_take_yields_nothing_but_cannot_be_read(tmp_path, empty):
    path = save(tmp_path, empty)
    assert list(kx.iter_chunks(path)) == []
    error = read_error(path)
    assert error.message == "the take has no frames"


def test_line_numbers_past_65535(tmp_path):
    text = take_text(tmp_path, make_take(560))
    assert text.count("\n") > 70_000
    text, line = set_leaf(text, 560, "FootRight", "Z", "x")
    assert line > 65_535
    error = read_error(save(tmp_path, text))
    assert error.line == line and "frame 560: joint FootRight: Z 'x' is not a number" in error.message


# ------------------------------------------------------------------------------------------
# Untrusted input: no DTD, no entity, nothing read from disk or network.

@pytest.fixture
def canary(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("CANARY-3141592653")
    return secret


@pytest.fixture
def web_server():
    requests = []

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            requests.append(self.path)
            self.send_response(200)
            self.end_headers()
            self.wfile.write(b'<!ENTITY leak "LEAKED-OVER-HTTP">')

        def log_message(self, *args):
            pass
    server = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}", requests
    server.shutdown()
    server.server_close()


FRAME_WITH = ("<ArrayOfSkeletonFrameHistory><SkeletonFrameHistory><KeyTime>{}</KeyTime>"
              "</SkeletonFrameHistory></ArrayOfSkeletonFrameHistory>\n")


def hostile_files(canary: Path, url: str) -> dict[str, str]:
    laughs = "".join(f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10))
    return {
        "external_entity": f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "file://{canary}">]>\n'
                           + FRAME_WITH.format("&x;"),
        "etc_passwd": '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
                      + FRAME_WITH.format("&x;"),
        "network_entity": f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "{url}/x">]>\n'
                          + FRAME_WITH.format("&x;"),
        "billion_laughs": f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY lol0 "lol">{laughs}]>\n'
                          + FRAME_WITH.format("&lol9;"),
        "parameter_entity": f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY % p SYSTEM "{url}/p"> %p;]>\n'
                            + FRAME_WITH.format("&leak;"),
        "external_dtd": f'<?xml version="1.0"?>\n<!DOCTYPE r SYSTEM "{url}/dtd">\n'
                        + FRAME_WITH.format("00:00:00"),
        "after_a_comment": f'<?xml version="1.0"?>\n<!-- a take -->\n'
                           f'<!DOCTYPE r [<!ENTITY x SYSTEM "file://{canary}">]>\n'
                           + FRAME_WITH.format("&x;"),
        "lowercase": f'<!doctype r [<!ENTITY x SYSTEM "file://{canary}">]>\n' + FRAME_WITH.format("&x;"),
    }


def test_dtds_and_entities_are_refused_before_parsing(tmp_path, canary, web_server, monkeypatch):
    url, requests = web_server
    opened = []
    real_iterparse = etree.iterparse
    monkeypatch.setattr(etree, "iterparse", lambda *a, **k: opened.append(a) or real_iterparse(*a, **k))
    for name, text in hostile_files(canary, url).items():
        path = save(tmp_path, text, f"{name}.xml")
        error = read_error(path)
        assert error.message == "DTDs and entities are not allowed in a take", name
        declaration = re.search("<!doctype", text, flags=re.I).start()
        assert error.line == line_at(text, declaration), name
        assert "CANARY" not in str(error) and "root:" not in str(error)
    assert opened == []            # lxml never opened any of them
    assert requests == []


def test_the_parser_refuses_them_too(tmp_path, canary, web_server, monkeypatch):
    # Even with the prolog check out of the way, nothing is resolved, loaded or fetched.
    url, requests = web_server
    monkeypatch.setattr(kx.prolog, "_scan_prolog", lambda head, at_eof, path: kx.prolog._Prolog(True, None))
    for name, text in hostile_files(canary, url).items():
        path = save(tmp_path, text, f"{name}.xml")
        with pytest.raises(InputError) as caught:
            kx.read_take(path)
        assert caught.value.exit_code == 2
        assert "CANARY" not in str(caught.value) and "LEAKED" not in str(caught.value)
    assert requests == []
    options = kx.layout._ITERPARSE_OPTIONS
    assert (options["resolve_entities"], options["no_network"], options["load_dtd"]) == (False, True, False)


def test_utf16_doctype_is_refused(tmp_path, canary):
    text = f'<?xml version="1.0" encoding="UTF-16"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "file://{canary}">]>\n' \
           + FRAME_WITH.format("&x;")
    for encoded in (text.encode("utf-16"), text.encode("utf-16-le"), b"\xef\xbb\xbf" + text.encode()):
        error = read_error(save(tmp_path, encoded))
        assert error.message == "DTDs and entities are not allowed in a take"


def test_undeclared_entity_is_malformed(tmp_path, generated):
    text, line = edit(generated, 1, "Head", "<X>", "<X>&x;")
    error = read_error(save(tmp_path, text))
    assert "malformed XML" in error.message and "'x' not defined" in error.message
    assert error.line == line


def test_command_exits_2_and_leaves_everything_as_it_was(tmp_path, canary, capsys):
    path = save(tmp_path, hostile_files(canary, "http://127.0.0.1:9")["etc_passwd"], "evil.xml")
    before = path.read_bytes()
    assert cli.main(["repair", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:2: DTDs and entities are not allowed" in err
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evil.xml", "secret.txt"]


def test_sha_of_what_was_read_is_what_was_written(tmp_path):
    path = tmp_path / "s.xml"
    kx.write_take(make_take(5), path)
    assert sidecar.read_sidecar(path)["xml_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert os.path.getsize(path) == sidecar.read_sidecar(path)["xml_bytes"]
