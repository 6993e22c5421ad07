"""The driver streaming depth from the virtual Kinect: bit-exact frames, loss, corruption,
unplug / replug and stalls. Every read has a timeout so nothing can hang."""

import threading
import time

import numpy as np
import pytest

from kiosk_mocap.sensor import protocol as P
from kiosk_mocap.sensor.depth import raw_to_mm_table
from kiosk_mocap.sensor.kinect import Kinect, wait_for_kinect
from kiosk_mocap.sensor.sources import ArraySource, MM, TestPattern
from kiosk_mocap.sensor.stream import Reassembler, StreamEnded
from kiosk_mocap.sensor.transport import DeviceGone, IsoPacket
from kiosk_mocap.sensor.virtual import Faults, VirtualKinect, VirtualTransport



@pytest.fixture(autouse=True)
def no_stream_thread_outlives_its_test():
    yield
    deadline = time.monotonic() + 2
    while any(t.name == "virtual-kinect-iso" for t in threading.enumerate()):
        assert time.monotonic() < deadline, "a depth stream thread was not shut down"
        time.sleep(0.01)


def _open(vk):
    return Kinect.open(VirtualTransport(vk), command_timeout_ms=200)


def test_300_frames_without_loss_arrive_bit_exact():
    src = TestPattern(count=300)
    vk = VirtualKinect(source=src)
    with _open(vk) as k:
        stream = k.start_depth(when_full="wait")
        table = k.mm_table
        last_ts = None
        for i in range(300):
            f = stream.read(timeout=5)
            want = src.frame(i)
            assert f.index == i and f.complete
            assert np.array_equal(f.raw, want), f"frame {i} differs"
            assert np.array_equal(f.mm, table[want])
            if last_ts is not None:        # 30 Hz on a 60 MHz clock
                assert abs(((f.timestamp - last_ts) & 0xFFFFFFFF) - 2_000_000) < 7500
            last_ts = f.timestamp
        assert f.time_s == pytest.approx(299 / 30, abs=0.001)
        c = stream.snapshot()
    assert (c.frames, c.dropped_frames, c.lost_packets, c.bad_packets) == (300, 0, 0, 0)
    assert c.packets == 300 * 242 == vk.stats.packets_sent
    assert vk.stats.frames_sent == 300


def _check_against_source(f, want, table):
    rows = f.valid_rows
    assert np.array_equal(f.raw[rows], want[rows])
    assert np.array_equal(f.mm[rows], table[want][rows])
    assert (f.raw[~rows] == P.RAW_NO_READING).all() and (f.mm[~rows] == 0).all()


def _stream_all(vk, n):
    """Read until the device has sent its n frames and everything has been delivered."""
    frames = []
    with _open(vk) as k:
        stream = k.start_depth(when_full="wait")
        while True:
            try:
                frames.append(stream.read(timeout=0.5))
            except StreamEnded:
                break
        c = stream.snapshot()
        table = k.mm_table
    assert vk.stats.frames_sent == n
    return frames, c, table


def _identify_all(frames, src, n):
    """Which source frame each delivered frame is. The first is found by search (on its valid
    rows); the rest follow from the device clock: frames are 1/30 s = 2e6 ticks apart."""
    first = frames[0]
    i0 = next(i for i in range(n)
              if np.array_equal(first.raw[first.valid_rows], src.frame(i)[first.valid_rows]))
    return [i0 + round(((f.timestamp - first.timestamp) & 0xFFFFFFFF) / 2_000_000)
            for f in frames]


def test_one_percent_packet_loss_delivers_only_correct_data_and_counts_add_up():
    n = 120
    src = TestPattern(count=n)
    vk = VirtualKinect(source=src, faults=Faults(packet_loss=0.01, seed=7))
    frames, c, table = _stream_all(vk, n)
    assert vk.stats.packets_lost > 100                 # the fault really fired
    # counters: every packet the device numbered is either received or counted lost
    assert c.packets + c.lost_packets == vk.stats.packets_sent
    assert c.lost_packets == vk.stats.packets_lost
    # every frame the device sent is delivered or counted dropped
    assert c.frames + c.dropped_frames + c.overflow_frames == n
    assert c.frames == len(frames) and c.partial_frames > 0
    seen = _identify_all(frames, src, n)
    for f, i in zip(frames, seen):
        _check_against_source(f, src.frame(i), table)
        # lost packets invalidate at most 3 rows each (1748 bytes ~ 2 rows plus straddlers)
        assert (~f.valid_rows).sum() <= 3 * f.lost_packets + 3
    assert seen == sorted(seen) and len(set(seen)) == len(seen)


def test_corrupted_headers_never_yield_wrong_valid_data():
    n = 60
    src = TestPattern(count=n)
    vk = VirtualKinect(source=src, faults=Faults(corrupt_headers=0.01, packet_loss=0.005,
                                                 seed=3))
    frames, c, table = _stream_all(vk, n)
    assert vk.stats.packets_corrupted > 50
    assert c.bad_packets > 0
    # a corrupted sequence number makes the gap unknowable: each re-sync may count the frame
    # it abandons twice, never more
    assert n - c.resyncs <= c.frames + c.dropped_frames <= n + c.resyncs
    assert len(frames) >= 5
    seen = _identify_all(frames, src, n)
    assert seen == sorted(set(seen))
    for f, i in zip(frames, seen):
        _check_against_source(f, src.frame(i), table)


def test_unplug_mid_stream_errors_within_a_second_and_replug_brings_it_back():
    vk = VirtualKinect(source=TestPattern(), realtime=True)
    transport = VirtualTransport(vk)
    k = Kinect.open(transport, command_timeout_ms=200)
    serial = k.serial
    stream = k.start_depth()
    for _ in range(5):
        stream.read(timeout=2)
    t_unplug = time.monotonic()
    threading.Timer(0.1, vk.unplug).start()
    with pytest.raises(DeviceGone) as e:
        while True:
            stream.read(timeout=2)
    assert time.monotonic() - t_unplug < 1.1
    assert "unplugged" in str(e.value) and e.value.hint
    with pytest.raises(DeviceGone):        # the error stays; no hang on further reads
        stream.read(timeout=0.5)
    t0 = time.monotonic()
    k.close()                              # clean shutdown on a vanished device
    assert time.monotonic() - t0 < 1.5
    assert transport.list_devices() == []
    threading.Timer(0.3, vk.replug).start()
    with wait_for_kinect(transport, serial, timeout_s=5, command_timeout_ms=200) as k2:
        assert k2.serial == serial
        s2 = k2.start_depth()
        frame = s2.read(timeout=2)
        assert frame.raw.shape == (480, 640)


def test_unplug_after_n_frames_fault():
    vk = VirtualKinect(source=TestPattern(), faults=Faults(unplug_after_frames=10))
    with _open(vk) as k:
        stream = k.start_depth(when_full="wait")
        got = 0
        with pytest.raises(DeviceGone):
            for _ in range(100):
                stream.read(timeout=2)
                got += 1
    assert 5 <= got <= 10


def test_stall_gives_a_clear_timeout_then_the_stream_resumes():
    vk = VirtualKinect(source=TestPattern(), realtime=True)
    with _open(vk) as k:
        stream = k.start_depth()
        stream.read(timeout=2)
        vk.stall(0.8)
        t0 = time.monotonic()
        with pytest.raises(StreamEnded, match="no depth frame arrived within 0.3 s") as e:
            while True:
                stream.read(timeout=0.3)
        assert time.monotonic() - t0 < 1.0 and "power" in e.value.hint
        f = stream.read(timeout=2)
        assert f.complete


def test_realtime_stream_runs_at_30_hz():
    vk = VirtualKinect(source=TestPattern(), realtime=True)
    with _open(vk) as k:
        stream = k.start_depth()
        first = stream.read(timeout=2)
        t0 = time.monotonic()
        for _ in range(15):
            f = stream.read(timeout=2)
        elapsed = time.monotonic() - t0
    # Paced by the wall clock (not as fast as it can), with room for a busy machine.
    assert 0.4 < elapsed < 1.0, elapsed
    # Device timestamps step by whole 30 Hz frames and follow the wall clock. More than 15 steps
    # only when a busy machine left no transfer queued for a frame (lost at the device, as on
    # real hardware) or the reader fell behind a full queue; both are counted.
    span = f.time_s - first.time_s
    frames = round(span * 30)
    assert span == pytest.approx(frames / 30, abs=0.005)
    assert frames >= 15 and abs(span - elapsed) < 0.2, (span, elapsed)
    assert frames == 15 or vk.stats.packets_unqueued + stream.counters.overflow_frames > 0


def test_millimetre_source_goes_through_the_device_calibration():
    table = raw_to_mm_table(VirtualKinect().calibration)
    mm = np.full((480, 640), 2000, dtype=np.uint16)
    mm[:, :100] = 0
    vk = VirtualKinect(source=ArraySource([mm], units=MM))
    with _open(vk) as k:
        f = k.start_depth(when_full="wait").read(timeout=5)
    assert (f.mm[:, :100] == 0).all()
    assert np.abs(f.mm[:, 100:].astype(int) - 2000).max() <= 10   # one disparity step


def _packets(frames_raw, seq0=0, drop=()):
    """Wire packets for raw frames, as the virtual device builds them; `drop` = global
    packet indices to lose."""
    from kiosk_mocap.sensor.depth import pack_11bit
    out = []
    seq = seq0
    g = 0
    for fi, raw in enumerate(frames_raw):
        data = pack_11bit(raw)
        n = P.packets_per_frame(len(data))
        for k in range(n):
            flag = 0x70 | (1 if k == 0 else 5 if k == n - 1 else 2)
            hdr = P.PacketHeader(flag, seq, 1000 + fi).pack()
            if g not in drop:
                out.append(IsoPacket(0, hdr + data[k * 1748:(k + 1) * 1748]))
            seq = (seq + 1) & 0xFF
            g += 1
    return out


def test_reassembler_places_frames_across_a_lost_boundary():
    src = TestPattern()
    raws = [src.frame(i) for i in range(3)]
    # lose the end of frame 0 and the start of frame 1 (packets 241 and 242)
    pk = _packets(raws, seq0=250, drop={241, 242})
    r = Reassembler()
    out = []
    r.feed(pk, out)
    assert len(out) == 3 and r.c.lost_packets == 2 and r.c.dropped_frames == 0
    assert [f.timestamp for f in out] == [1000, 1001, 1002]
    assert out[0].missing == [(241 * 1748, 422400)]
    assert out[1].missing == [(0, 1748)]
    assert out[2].missing == []


def test_reassembler_drops_and_counts_after_a_long_gap():
    src = TestPattern()
    raws = [src.frame(i) for i in range(3)]
    pk = _packets(raws, drop=set(range(100, 110)))        # 10 in a row inside frame 0
    r = Reassembler()
    out = []
    r.feed(pk, out)
    assert len(out) == 2 and r.c.dropped_frames == 1 and r.c.resyncs == 1
    # joining mid-stream: a frame whose start was never seen is dropped, once
    r2 = Reassembler()
    out2 = []
    r2.feed(pk[50:], out2)
    assert len(out2) == 2 and r2.c.dropped_frames == 1
