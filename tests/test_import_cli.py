"""`kiosk-mocap import` and format detection."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from kiosk_mocap import cli
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import detect
from realdata import DATA

MSRC_FILE = DATA / "msrc12" / "P1_2_5A_p08.csv"
BVH_FILE = DATA / "cmu" / "cmu_08_01.bvh"
THESIS_XML = DATA / "thesis_appendix_a.xml"


def _utkinect_text(frames: int = 3) -> str:
    rows = []
    for f in range(frames):
        joints = np.column_stack([np.linspace(-0.3, 0.3, 20), np.full(20, 0.1 * f), np.full(20, 2.0)])
        rows.append(" ".join([str(10 + f)] + [f"{v:.4f}" for v in joints.ravel()]))
    return "\n".join(rows) + "\n"


# ------------------------------------------------------------------ detection


def test_detects_the_real_files_by_content(tmp_path):
    # Copies with misleading names: the content decides.
    for source, expected in ((MSRC_FILE, "msrc12"), (BVH_FILE, "bvh"), (THESIS_XML, "kinect-xml")):
        copy = tmp_path / f"{expected}.txt"
        shutil.copyfile(source, copy)
        assert detect.detect_format(copy) == expected
    utk = tmp_path / "joints.csv"
    utk.write_text(_utkinect_text())
    assert detect.detect_format(utk) == "utkinect"


def test_detection_of_text_variants():
    assert detect.detect_format_of_text("\ufeff\r\n  HIERARCHY\r\nROOT Hips") == "bvh"
    assert detect.detect_format_of_text('<?xml version="1.0"?>\n<ArrayOfSkeletonFrameHistory>') == "kinect-xml"
    msrc_line = " ".join(["123"] + ["0"] * 80)
    assert detect.detect_format_of_text(msrc_line + "\n" + msrc_line) == "msrc12"
    # A head cut mid-line does not spoil the verdict.
    assert detect.detect_format_of_text(msrc_line + "\n" + msrc_line[:50], complete=False) == "msrc12"


@pytest.mark.parametrize("text, message", [
    ("", "empty"),
    ("<html><body>hi</body></html>", "not a Kinect XML take"),
    ("1 2 3\n4 5 6\n", "lines of 3 numbers"),
    (" ".join(["1"] * 81) + "\n" + " ".join(["1"] * 61) + "\n", "lines of 61, 81 numbers"),
    ("time,x,y,z\n1,2,3,4\n", "beginning with 'time,x,y,z'"),
])
def test_unknown_formats_say_what_they_saw(text, message):
    with pytest.raises(InputError) as caught:
        detect.detect_format_of_text(text, "mystery.dat")
    assert message in caught.value.message
    assert "MSRC-12" in caught.value.hint and "--format" in caught.value.hint


def test_detecting_a_missing_file():
    with pytest.raises(InputError, match="no such file"):
        detect.detect_format("does/not/exist.csv")


# ------------------------------------------------------------------ the command


@pytest.fixture()
def run(monkeypatch, capsys):
    # Only the import command is registered, so these tests do not depend on the others.
    monkeypatch.setattr(cli, "COMMANDS", {"import": "import_"})

    def run_import(*argv: str) -> tuple[int, str, str]:
        code = cli.main(["import", *map(str, argv)])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return run_import


def test_imports_msrc12(run, tmp_path):
    from kiosk_mocap.formats.kinect_xml import read_take

    out = tmp_path / "gesture.xml"
    code, stdout, stderr = run(MSRC_FILE, "-o", out)
    assert code == 0, stderr
    assert "864 frames" in stdout and "msrc12, detected" in stdout and "fps" in stdout
    assert "20 leading frame(s) without a skeleton dropped" in stdout
    take = read_take(out)
    assert len(take) == 864
    raw = np.loadtxt(MSRC_FILE)[20:]
    np.testing.assert_allclose(take.positions, raw[:, 1:].reshape(-1, 20, 4)[:, :, :3], atol=1e-6)
    np.testing.assert_allclose(take.times, (raw[:, 0] - raw[0, 0]) / 1e6, atol=1e-6)
    assert take.meta.get("importer") == "msrc12"


def test_imports_bvh_with_options(run, tmp_path):
    from kiosk_mocap.formats.kinect_xml import read_take

    out = tmp_path / "walk.xml"
    code, stdout, stderr = run(BVH_FILE, "-o", out, "--distance", "3", "--sensor-height", "1.0",
                               "--units", "cmu")
    assert code == 0, stderr
    assert "277 frames" in stdout and "120.00 fps" in stdout
    assert "motionbuilder joint names" in stdout and "units cmu," in stdout
    assert "1 rest frame(s) dropped" in stdout
    take = read_take(out)
    assert len(take) == 277
    assert np.mean(take.positions[:, 0, 2]) == pytest.approx(3.0, abs=1e-3)
    assert take.times[1] == pytest.approx(1 / 120, abs=1e-6)


def test_imports_utkinect_with_fps(run, tmp_path):
    from kiosk_mocap.formats.kinect_xml import read_take

    source = tmp_path / "joints_s01_e01.txt"
    source.write_text(_utkinect_text(4))
    code, stdout, stderr = run(source, "--fps", "15")
    assert code == 0, stderr
    assert "4 frames" in stdout and "0.20 s" in stdout and "15.00 fps" in stdout
    take = read_take(tmp_path / "joints_s01_e01.xml")     # default: beside the source
    np.testing.assert_allclose(take.times, [0, 1 / 15, 2 / 15, 3 / 15], atol=1e-6)


def test_broken_input_exits_2_and_writes_nothing(run, tmp_path):
    lines = MSRC_FILE.read_text().splitlines()[:60]
    lines[41] = lines[41] + " 0.5"
    source = tmp_path / "broken.csv"
    source.write_text("\n".join(lines) + "\n")
    out = tmp_path / "TAKE.xml"
    code, stdout, stderr = run(source, "-o", out)
    assert code == 2
    assert "broken.csv:42:" in stderr and "82 values, expected 81" in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.csv"]   # no take, no sidecar


def test_refuses_to_overwrite_without_force(run, tmp_path):
    out = tmp_path / "take.xml"
    out.write_text("precious")
    code, _, stderr = run(MSRC_FILE, "-o", out)
    assert code == 2 and "already exists" in stderr and "--force" in stderr
    assert out.read_text() == "precious"
    code, _, stderr = run(MSRC_FILE, "-o", out, "--force")
    assert code == 0, stderr
    assert out.read_text() != "precious"


@pytest.mark.parametrize("args, message", [
    (["--units", "cm"], "--units applies to BVH input only"),
    (["--distance", "2", "--sensor-height", "1"], "--distance, --sensor-height apply to BVH"),
    (["--fps", "30"], "--fps does not apply to MSRC-12"),
    (["--format", "bvh"], "must begin with HIERARCHY"),
    (["--format", "utkinect"], "81 values, expected 61"),
])
def test_options_that_do_not_fit_the_input(run, tmp_path, args, message):
    code, _, stderr = run(MSRC_FILE, "-o", tmp_path / "t.xml", *args)
    assert code == 2 and message in stderr
    assert not list(tmp_path.iterdir())


def test_bad_arguments_and_unknown_formats(run, tmp_path):
    with pytest.raises(SystemExit) as caught:
        run(MSRC_FILE, "-o", tmp_path / "t.xml", "--distance", "-1")
    assert caught.value.code == 2
    mystery = tmp_path / "mystery.dat"
    mystery.write_text("hello\n")
    code, _, stderr = run(mystery, "-o", tmp_path / "t.xml")
    assert code == 2 and "cannot tell the format" in stderr
    code, _, stderr = run(THESIS_XML, "-o", tmp_path / "t.xml")
    assert code == 2 and "Kinect XML take already" in stderr
    code, _, stderr = run(tmp_path / "missing.csv", "-o", tmp_path / "t.xml")
    assert code == 2 and "no such file" in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mystery.dat"]
