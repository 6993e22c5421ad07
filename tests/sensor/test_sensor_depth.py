import numpy as np
import pytest

from kiosk_mocap.sensor import depth as D
from kiosk_mocap.sensor.virtual import REALISTIC_CALIBRATION


def bit_serial_unpack(packed: bytes, count: int, bits: int = 11) -> list[int]:
    """The protocol notes' definition, one bit at a time: pixel k is stream bits
    bits*k .. bits*k+bits-1, most significant first."""
    out = []
    for k in range(count):
        v = 0
        for b in range(bits * k, bits * k + bits):
            v = (v << 1) | ((packed[b // 8] >> (7 - b % 8)) & 1)
        out.append(v)
    return out


def test_unpack_matches_bit_serial_reference_and_first_pixel_formula():
    rng = np.random.default_rng(4)
    packed = bytes(rng.integers(0, 256, 640 * 480 * 11 // 8, dtype=np.uint8))
    got = D.unpack_11bit(packed)
    ref = bit_serial_unpack(packed[:11 * 40], 8 * 40)
    assert got.ravel()[:320].tolist() == ref
    # somewhere in the middle of the frame too
    off = 11 * 20000
    assert got.ravel()[8 * 20000:8 * 20000 + 16].tolist() == \
        bit_serial_unpack(packed[off:off + 22], 16)
    assert got[0, 0] == (packed[0] << 3) | (packed[1] >> 5)


def test_pack_is_inverse_and_generic_unpacker_agrees():
    rng = np.random.default_rng(5)
    raw = rng.integers(0, 2048, (480, 640)).astype(np.uint16)
    packed = D.pack_11bit(raw)
    assert len(packed) == 422400
    assert np.array_equal(D.unpack_11bit(packed), raw)
    assert np.array_equal(D.unpack_bits(packed, 11, raw.size).reshape(480, 640), raw)
    ten = (raw & 0x3FF)
    assert np.array_equal(D.unpack_bits(D.pack_bits(ten, 10), 10, ten.size).reshape(480, 640),
                          ten)
    with pytest.raises(ValueError):
        D.pack_11bit(np.full((480, 640), 2048, dtype=np.uint16))


def test_mm_table_matches_libfreenect_formula_values():
    table = D.raw_to_mm_table(D.FALLBACK_CALIBRATION)
    assert table.shape == (2048,) and table.dtype == np.uint16
    # the protocol notes' worked example (ZPD 120, ZPPS 0.1052, 7.5 cm, shift 200)
    assert table[600] == 703
    assert abs(int(table[800]) - 1194) <= 1
    assert table[1000] == 3948
    assert table[2047] == 0
    valid = table[table > 0]
    assert valid.max() <= 10000
    nz = np.flatnonzero(table[:2047])
    assert np.all(np.diff(table[nz].astype(int)) >= 0)      # monotonic where defined


def test_device_calibration_changes_the_table():
    a = D.raw_to_mm_table(D.FALLBACK_CALIBRATION)
    b = D.raw_to_mm_table(REALISTIC_CALIBRATION)
    assert not np.array_equal(a, b)


def test_mm_to_raw_round_trips_through_the_table():
    table = D.raw_to_mm_table(REALISTIC_CALIBRATION)
    raw = np.array([[600, 700, 800, 900, 1000, 2047]], dtype=np.uint16)
    mm = table[raw]
    back = D.mm_to_raw(mm, table)
    assert np.array_equal(table[back], mm)
    assert back[0, -1] == 2047


def test_rows_touching_bytes_covers_straddling_pixels():
    # bytes 0..1747 of packet 0 hold pixels 0..1270 fully and pixel 1271 partly (bits 13981..)
    rows = D.rows_touching_bytes([(0, 1748)])
    assert rows[:2].all() and not rows[2:].any()
    rows = D.rows_touching_bytes([(1748, 2 * 1748)])
    first = (8 * 1748) // 11
    last = (8 * 2 * 1748 - 1) // 11
    assert rows[first // 640] and rows[last // 640]
    assert rows.sum() == last // 640 - first // 640 + 1


def test_intrinsics():
    intr = D.intrinsics_from_calibration(D.FALLBACK_CALIBRATION)
    assert intr.fx == pytest.approx(120 / (2 * 0.1052))
    assert 55 < intr.horizontal_fov_deg < 62
    depth = np.zeros((480, 640), dtype=np.uint16)
    depth[240, 320] = 2000
    depth[240, 0] = 1000
    pts = intr.unproject(depth)
    assert pts[240, 320].tolist() == pytest.approx([0, 0, 2.0])
    assert pts[240, 0, 0] > 0          # image left = sensor's left = +X
