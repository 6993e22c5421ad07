"""The job queue in one process: planning, running, publishing, the reconciler, the commands.

The queue is a real SqliteHuey file in the test's folder; takes are real MSRC-12 motion. The
processes, kills and Redis are in test_jobs_processes.py.
"""

import hashlib
import json
import os
import subprocess
import sys

import pytest

from kiosk_mocap.capture.catalogue import delete_take, list_takes
from kiosk_mocap.capture.protocol import ProtocolError
from kiosk_mocap.capture.spool import Spool
from kiosk_mocap.cli import main
from kiosk_mocap.jobs import jobs_for_takes, take_finished
from kiosk_mocap.jobs.plan import Jobs, new_take_jobs, plan, submit
from kiosk_mocap.jobs.publish import MANIFEST, RESULTS
from kiosk_mocap.jobs.queue import Worker
from kiosk_mocap.jobs.reconcile import reconcile
from kiosk_mocap.jobs.runner import run_job

from jobs_support import DAY, write_take


@pytest.fixture
def spool(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    config = tmp_path / "config.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik", "thesis"]\n')
    monkeypatch.setenv("KIOSK_MOCAP_CONFIG", str(config))
    for name in ("STATE_DIRECTORY", "RUNTIME_DIRECTORY"):
        monkeypatch.delenv(name, raising=False)
    root = tmp_path / "spool"
    root.mkdir()
    return root


def open_jobs(spool):
    return Jobs.open(spool=spool)


def run_all(jobs):
    """What a consumer does: take each message off the queue and run its job."""
    while (task := jobs.queue.huey.dequeue()) is not None:
        if not jobs.queue.huey.is_revoked(task):
            run_job(jobs, task.args[0])


def sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_finished_take_is_converted_and_published_whole_with_its_manifest(spool, tmp_path, capsys):
    take = write_take(spool, "T0001", 4.0)
    ids = take_finished(None, spool, take)
    assert [i.split("-")[:2] for i in ids] == [["T0001", "convert"]]
    assert jobs_for_takes(None, spool) == {"T0001": {"convert": "queued"}}
    jobs = open_jobs(spool)
    run_all(jobs)
    assert jobs_for_takes(None, spool) == {"T0001": {"convert": "done"}}

    folder = spool / "outputs" / DAY / "T0001"
    manifest = json.loads((folder / MANIFEST).read_text())
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["T0001.humanik.bvh", "T0001.thesis.bvh", MANIFEST]
    # The manifest against the files, hashed here.
    for entry in manifest["files"]:
        path = folder / entry["path"]
        assert entry["bytes"] == path.stat().st_size and entry["sha256"] == sha(path)
    assert manifest["take"]["path"] == f"takes/{DAY}/T0001.xml"
    assert manifest["take"]["xml_sha256"] == sha(take)
    assert manifest["jobs"][0]["settings"]["profiles"] == ["humanik", "thesis"]
    assert manifest["software"]["name"] == "kiosk-mocap"
    # The same bytes as the convert command writes.
    for profile in ("humanik", "thesis"):
        direct = tmp_path / f"direct.{profile}.bvh"
        assert main(["convert", str(take), "-o", str(direct), "--profile", profile]) == 0
        assert direct.read_bytes() == (folder / f"T0001.{profile}.bvh").read_bytes()
    capsys.readouterr()
    assert main(["verify-outputs", str(spool / "outputs")]) == 0
    assert "1 of 1 folders match" in capsys.readouterr().out
    # No hidden leftovers beside the published folder.
    assert sorted(p.name for p in (spool / "outputs" / DAY).iterdir()) == ["T0001"]


def test_the_same_job_again_publishes_nothing_new(spool):
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    [job_id] = take_finished(None, spool, take)
    run_all(jobs)
    folder = spool / "outputs" / DAY / "T0001"
    before = {p.name: (p.stat().st_ino, sha(p)) for p in folder.iterdir()}
    # Enqueued again: the same job, already done, is not queued twice.
    assert take_finished(None, spool, take) == [job_id]
    assert jobs.queue.get(job_id)["state"] == "done"
    # Run again by force (a retry, or a reconciler that thought it lost): one result, untouched.
    submit(jobs, jobs.queue.get(job_id), force=True)
    run_all(jobs)
    after = {p.name: (p.stat().st_ino, sha(p)) for p in folder.iterdir()}
    assert after == before
    assert len(list((spool / "outputs" / RESULTS).iterdir())) == 1


def test_a_changed_take_gets_new_outputs_that_replace_the_old_in_one_step(spool):
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    take_finished(None, spool, take)
    run_all(jobs)
    folder = spool / "outputs" / DAY / "T0001"
    old = json.loads((folder / MANIFEST).read_text())["take"]["fingerprint"]
    write_take(spool, "T0002", 5.0, source=3)      # re-recorded: other motion under the same id
    os.replace(spool / "takes" / DAY / "T0002.xml", take)
    os.replace(spool / "takes" / DAY / "T0002.json", take.with_suffix(".json"))
    take_finished(None, spool, take)
    run_all(jobs)
    manifest = json.loads((folder / MANIFEST).read_text())
    assert manifest["take"]["fingerprint"] != old
    assert manifest["take"]["xml_sha256"] == sha(take)
    assert main(["verify-outputs", str(folder)]) == 0
    assert sorted(p.name for p in (spool / "outputs" / DAY).iterdir()) == ["T0001"]


def test_a_job_queued_before_its_take_changed_is_superseded_by_one_for_the_new_take(spool):
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    [first] = take_finished(None, spool, take)
    write_take(spool, "T0002", 4.0, source=5)
    os.replace(spool / "takes" / DAY / "T0002.xml", take)
    os.replace(spool / "takes" / DAY / "T0002.json", take.with_suffix(".json"))
    run_all(jobs)
    assert jobs.queue.get(first)["state"] == "superseded"
    manifest = json.loads((spool / "outputs" / DAY / "T0001" / MANIFEST).read_text())
    assert manifest["take"]["xml_sha256"] == sha(take)


def test_a_malformed_take_fails_once_with_the_commands_own_message(spool, capsys):
    good = write_take(spool, "T0001", 3.0)
    bad = spool / "takes" / DAY / "T0002.xml"
    # Frame 31's first X is not a number (as a hand edit or a bad tool might leave it).
    text = good.read_text()
    at = 0
    for _ in range(31 * 20 + 1):
        at = text.index("<X>", at) + 3
    bad.write_text(text[:at] + "0.1.2" + text[text.index("</X>", at):])
    expected = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "convert", str(bad), "-o",
                               str(spool / "x.bvh")], capture_output=True, text=True)
    assert expected.returncode == 2
    message = expected.stderr.strip().removeprefix("kiosk-mocap convert: ")
    jobs = open_jobs(spool)
    [bad_job] = take_finished(None, spool, bad)
    [good_job] = take_finished(None, spool, good)
    run_all(jobs)
    record = jobs.queue.get(bad_job)
    assert record["state"] == "failed" and record["attempts"] == 1 and record["input_error"]
    assert record["error"] == message and "T0002.xml:" in message
    # Not retried: no message left for it, and running it again does nothing.
    assert bad_job not in jobs.queue.waiting_ids()
    assert run_job(jobs, bad_job)["attempts"] == 1
    # It blocked nothing; the reconciler does not queue it again either.
    assert jobs.queue.get(good_job)["state"] == "done"
    assert not reconcile(jobs)
    assert not (spool / "outputs" / DAY / "T0002").exists()
    capsys.readouterr()
    assert main(["jobs", "--spool", str(spool)]) == 0
    listing = capsys.readouterr().out
    assert "failed" in listing and message.splitlines()[0] in listing


def test_the_reconciler_queues_what_the_spool_lacks_and_what_a_dead_worker_held(spool):
    take = write_take(spool, "T0001", 3.0)
    other = write_take(spool, "T0002", 3.0, source=2)
    jobs = open_jobs(spool)
    # T0001 was never handed to the queue (the service was down); T0002's job was taken by a
    # worker that died: running, its heartbeat from a process that no longer exists.
    [held] = take_finished(None, spool, other)
    jobs.queue.huey.storage.flush_queue()          # the message huey dropped with its consumer
    record = jobs.queue.get(held)
    dead = subprocess.Popen(["true"])
    dead.wait()
    record.update(state="running", worker=f"{Worker.me().host}:{dead.pid}", attempts=1)
    jobs.queue.save(record)
    jobs.queue.beat_job(held, Worker(Worker.me().host, Worker.me().boot, dead.pid))
    found = reconcile(jobs)
    assert found.requeued == [held]
    assert [j.split("-")[0] for j in found.missing] == ["T0001"]
    assert held in jobs.queue.waiting_ids()
    run_all(jobs)
    assert (spool / "outputs" / DAY / "T0001" / MANIFEST).is_file()
    assert (spool / "outputs" / DAY / "T0002" / MANIFEST).is_file()
    # A published folder deleted by hand is noticed and made again.
    import shutil
    shutil.rmtree(spool / "outputs" / DAY / "T0001")
    assert len(reconcile(jobs).missing) == 1
    run_all(jobs)
    assert main(["verify-outputs", str(spool / "outputs")]) == 0
    assert not reconcile(jobs)


def test_a_take_still_being_recorded_is_left_alone(spool):
    from kiosk_mocap.formats.kinect_xml import TakeWriter
    path = spool / "takes" / DAY / "T0003.xml"
    path.parent.mkdir(parents=True)
    writer = TakeWriter(path, {})
    try:
        jobs = open_jobs(spool)
        assert not reconcile(jobs)
        with pytest.raises(Exception, match="still being recorded"):
            take_finished(None, spool, path)
    finally:
        writer.close()


def test_enqueue_copies_a_take_from_outside_the_spool_and_says_so(spool, tmp_path, capsys):
    outside = write_take(tmp_path / "elsewhere", "walk", 3.0)
    assert main(["enqueue", "convert", str(outside), "--spool", str(spool)]) == 0
    out = capsys.readouterr().out
    assert "copied" in out and "queued walk-convert-" in out
    copied = list((spool / "takes").glob("*/walk.xml"))
    assert len(copied) == 1 and copied[0].read_bytes() == outside.read_bytes()
    assert copied[0].with_suffix(".json").read_bytes() == outside.with_suffix(".json").read_bytes()
    assert main(["enqueue", "convert", str(outside), "--spool", str(spool)]) == 0
    assert "already queued" in capsys.readouterr().out


def test_jobs_cancel_and_retry(spool, capsys):
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    [job_id] = take_finished(None, spool, take)
    assert main(["jobs", "cancel", job_id, "--spool", str(spool)]) == 0
    assert jobs.queue.get(job_id)["state"] == "cancelled"
    assert job_id not in jobs.queue.waiting_ids()
    run_all(jobs)
    run_job(jobs, job_id)
    assert not (spool / "outputs").exists()
    assert main(["jobs", "retry", job_id, "--spool", str(spool)]) == 0
    assert job_id in jobs.queue.waiting_ids()
    run_all(jobs)
    capsys.readouterr()
    assert main(["jobs", "--json", "--spool", str(spool)]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [(j["id"], j["state"]) for j in listed["jobs"]] == [(job_id, "done")]
    assert main(["jobs", "retry", "T9999-convert-00000000", "--spool", str(spool)]) == 2


def test_report_fill_and_interpolate_jobs(spool):
    a = write_take(spool, "T0001", 3.0)
    b = write_take(spool, "T0002", 3.0, source=4)
    jobs = open_jobs(spool)
    submit(jobs, plan(jobs, "report", [jobs.spool.ref(a)]))
    submit(jobs, plan(jobs, "fill", [jobs.spool.ref(a)], {"method": "linear"}))
    [joined] = [submit(jobs, plan(jobs, "interpolate", [jobs.spool.ref(a), jobs.spool.ref(b)]))]
    run_all(jobs)
    run_all(jobs)        # the joined take's own jobs, queued by the interpolate job
    folder = spool / "outputs" / DAY / "T0001"
    names = {p.name for p in folder.iterdir()}
    assert {"T0001.report.txt", "T0001.report.png", "T0001.report.json",
            "T0001.filled.xml", "T0001.filled.json"} <= names
    assert (folder / "T0001.report.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "foot skate" in (folder / "T0001.report.txt").read_text()
    assert jobs.queue.get(joined)["state"] == "done"
    joined_take = spool / "takes" / DAY / "T0001+T0002-slerp.xml"
    assert joined_take.is_file()
    assert (spool / "outputs" / DAY / "T0001+T0002-slerp" / "T0001+T0002-slerp.humanik.bvh").is_file()
    assert main(["verify-outputs", str(spool / "outputs")]) == 0

    # The service's take list shows the joined take after the first it joins, with its jobs,
    # and deletes it by its id; nothing else that looks like one.
    takes = Spool(spool)
    rows = list_takes(takes, None)
    assert [r["id"] for r in rows] == ["T0001", "T0001+T0002-slerp", "T0002"]
    assert rows[1]["jobs"]["convert"] == "done" and rows[1]["frames"] > 0
    for bad in ("T0001+T0002", "T0001+../T0002-slerp", "T1+T0002-slerp"):
        with pytest.raises(ProtocolError, match="not a take id"):
            delete_take(takes, bad, None)
    assert delete_take(takes, "T0001+T0002-slerp", None)["path"] == f"takes/{DAY}/T0001+T0002-slerp.xml"
    assert not joined_take.exists() and [r["id"] for r in list_takes(takes, None)] == ["T0001", "T0002"]


def test_verify_outputs_finds_a_changed_a_missing_and_an_extra_file(spool, capsys):
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    take_finished(None, spool, take)
    run_all(jobs)
    folder = spool / "outputs" / DAY / "T0001"
    (folder / "T0001.thesis.bvh").unlink()
    bvh = folder / "T0001.humanik.bvh"
    data = bytearray(bvh.read_bytes())
    data[-10] ^= 1
    bvh.unlink()            # published files are hard links to the stored result: not in place
    bvh.write_bytes(bytes(data))
    (folder / "notes.txt").write_text("hi")
    capsys.readouterr()
    assert main(["verify-outputs", str(folder)]) == 1
    out = capsys.readouterr().out
    assert "T0001.thesis.bvh: missing" in out
    assert "T0001.humanik.bvh: its SHA-256 differs" in out
    assert "notes.txt: not in the manifest" in out
    assert main(["verify-outputs", str(spool / "takes")]) == 2


def test_batch_processes_what_is_out_of_date_and_says_what_failed(spool, tmp_path, capsys):
    write_take(spool, "T0001", 3.0)
    write_take(spool, "T0002", 3.0, source=1, day="2026-12-20")
    (spool / "takes" / DAY / "T0003.xml").write_text("<ArrayOfSkeletonData>")
    assert main(["batch", "--spool", str(spool), "--since", DAY]) == 1
    out = capsys.readouterr().out
    assert "batch: 1 processed, 0 up to date, 1 failed" in out
    assert "T0003.xml" in out
    assert not (spool / "outputs" / "2026-12-20").exists()
    assert main(["batch", "--spool", str(spool)]) == 1
    assert "batch: 1 processed, 1 up to date, 1 failed" in capsys.readouterr().out
    (spool / "takes" / DAY / "T0003.xml").unlink()
    assert main(["batch", "--spool", str(spool)]) == 0
    assert "batch: 0 processed, 2 up to date, 0 failed" in capsys.readouterr().out
    # A folder outside the spool: its takes are copied in first.
    outside = write_take(tmp_path / "usb", "extra", 3.0, source=6)
    assert main(["batch", "--spool", str(spool), str(outside.parent.parent)]) == 0
    assert "batch: 1 processed" in capsys.readouterr().out
    assert list((spool / "outputs").glob("*/extra/manifest.json"))


def test_batch_logs_progress_lines_when_not_on_a_terminal(spool, tmp_path):
    from jobs_support import environment, kiosk
    for i in range(2):
        write_take(spool, f"T000{i}", 2.0, source=i)
    config = tmp_path / "convert-only.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\n')
    done = kiosk(environment(tmp_path, config), "batch", "--spool", spool)
    assert done.returncode == 0, done.stderr
    assert "2 takes to process" in done.stderr
    assert "2 of 2 takes" in done.stderr and "frames/s" in done.stderr
    assert "\x1b" not in done.stderr and "\r" not in done.stderr
    assert "batch: 2 processed, 0 up to date, 0 failed" in done.stdout


def test_a_full_disk_while_publishing_leaves_the_old_outputs_intact(spool, tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    shared = tmp_path / "share"
    shared.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(shared)]).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        config = tmp_path / "share.toml"
        config.write_text(f'[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik", "thesis"]\n'
                          f'[paths]\nshared = "{shared}"\n')
        jobs = Jobs.open(spool=spool, config_path=config)
        assert jobs.spool.outputs == shared / "outputs"
        take = write_take(spool, "T0001", 3.0)
        run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
        folder = shared / "outputs" / DAY / "T0001"
        before = {p.name: p.read_bytes() for p in folder.iterdir()}
        # The take is re-recorded, longer, and the share fills up.
        longer = write_take(spool, "T0009", 20.0, source=2)
        os.replace(longer, take)
        os.replace(longer.with_suffix(".json"), take.with_suffix(".json"))
        filler = shared / "filler"
        with open(filler, "wb") as stream:
            try:
                while True:
                    stream.write(b"\0" * 65536)
                    stream.flush()
            except OSError:
                pass
        record = run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
        assert record["state"] == "queued" and record["attempts"] == 1     # tried again later
        assert "the disk is full" in record["error"]
        assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
        assert main(["verify-outputs", str(folder)]) == 0
        assert not [p for p in (shared / "outputs" / DAY).iterdir() if p.name != "T0001"]
        assert not [p for p in (shared / "outputs" / RESULTS).rglob(".*.tmp")]
        # Space again: the retry publishes the new take's outputs.
        filler.unlink()
        run_job(jobs, record["id"])
        assert json.loads((folder / MANIFEST).read_text())["take"]["xml_sha256"] == sha(take)
    finally:
        subprocess.run(["umount", "-l", str(shared)])


def test_convert_writes_every_configured_format(spool, tmp_path):
    config = tmp_path / "formats.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik"]\nformats = ["bvh", "glb", "ma"]\n')
    take = write_take(spool, "T0001", 3.0)
    jobs = Jobs.open(spool=spool, config_path=config)
    submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0])
    run_all(jobs)
    folder = spool / "outputs" / DAY / "T0001"
    assert sorted(p.name for p in folder.iterdir()) == [
        "T0001.humanik.bvh", "T0001.humanik.glb", "T0001.humanik.ma", MANIFEST]
    assert (folder / "T0001.humanik.glb").read_bytes()[:4] == b"glTF"
    assert "requires maya" in (folder / "T0001.humanik.ma").read_text()[:2000]
    import pygltflib
    gltf = pygltflib.GLTF2().load_binary(str(folder / "T0001.humanik.glb"))
    assert gltf.animations and "Hips" in {node.name for node in gltf.nodes}
