"""Publishing, durability and retention on real files: the barrier with and without syncfs, a
take edited in place behind the worker's back, old results and ledger records pruned."""

import os
import struct
import time

from kiosk_mocap.cli import main
from kiosk_mocap.jobs import durable
from kiosk_mocap.jobs.plan import Jobs, new_take_jobs, submit
from kiosk_mocap.jobs.publish import MANIFEST, RESULTS
from kiosk_mocap.jobs.retention import prune
from kiosk_mocap.jobs.runner import run_job
from kiosk_mocap.jobs.spool import RACY_S

from jobs_support import DAY, write_take
from test_jobs import open_jobs, run_all, sha, spool  # noqa: F401  (spool is a fixture)


def test_a_folder_is_published_whole_with_fsyncs_where_there_is_no_syncfs(spool, monkeypatch):
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    synced = []
    monkeypatch.setattr(durable, "SYNCFS", False)
    real_fsync = durable.fsync_path
    monkeypatch.setattr(durable, "fsync_path", lambda path: (synced.append(path.name), real_fsync(path)))
    record = run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
    assert record["state"] == "done"
    folder = spool / "outputs" / DAY / "T0001"
    assert main(["verify-outputs", str(folder)]) == 0
    # Every file of the result and of the folder, and both folders, before anything was renamed.
    assert {"T0001.humanik.bvh", "T0001.thesis.bvh", MANIFEST, ".result.json"} <= set(synced)
    assert sum(name.endswith(".tmp") for name in synced) == 2


def test_a_take_edited_in_place_with_its_mtime_put_back_is_not_taken_for_the_planned_one(spool):
    take = write_take(spool, "T0001", 3.0)
    time.sleep(RACY_S * 2)      # a hash trusted for this file as it is now
    jobs = open_jobs(spool)
    job_id = submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0])
    assert jobs.queue.get(job_id)["seen"][0]["xml_stat"] is not None
    # One digit changed where it stood, the size and the mtime as they were: only ctime tells.
    before = os.stat(take)
    data = bytearray(take.read_bytes())
    at = data.index(b"<X>") + 3
    data[at + 2] = ord("7") if data[at + 2] != ord("7") else ord("3")
    with open(take, "r+b") as stream:
        stream.write(data)
    os.utime(take, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert os.stat(take).st_size == before.st_size and os.stat(take).st_mtime_ns == before.st_mtime_ns
    assert run_job(jobs, job_id)["state"] == "superseded"
    run_all(jobs)
    manifest = (spool / "outputs" / DAY / "T0001" / MANIFEST).read_text()
    assert sha(take) in manifest


def test_every_file_a_convert_job_makes_is_the_one_convert_o_makes(spool, tmp_path):
    """Byte for byte, against `kiosk-mocap convert TAKE -o NAME`, whatever NAME is (a glb's
    scene, skin and animation are named after the take, not after the output file)."""
    config = tmp_path / "formats.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik", "kinect"]\n'
                      'formats = ["bvh", "glb", "ma"]\n')
    take = write_take(spool, "T0001", 3.0)
    jobs = Jobs.open(spool=spool, config_path=config)
    assert run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))["state"] == "done"
    folder = spool / "outputs" / DAY / "T0001"
    made = sorted(p for p in folder.iterdir() if p.name != MANIFEST)
    assert len(made) == 6
    by_hand = tmp_path / "by-hand"
    by_hand.mkdir()
    for path in made:
        profile = path.name.split(".")[1]
        assert main(["convert", str(take), "-o", str(by_hand / path.name), "--profile", profile]) == 0
        assert (by_hand / path.name).read_bytes() == path.read_bytes(), path.name
    other = by_hand / "Walk.glb"
    assert main(["convert", str(take), "-o", str(other), "--profile", "humanik"]) == 0
    assert other.read_bytes() == (folder / "T0001.humanik.glb").read_bytes()
    assert '"name":"T0001"' in glb_chunks(other)[0].replace(" ", "")


def glb_chunks(path):
    """A GLB's JSON text (its padding off) and binary buffer, read by the format's layout."""
    data = path.read_bytes()
    assert data[:4] == b"glTF" and struct.unpack_from("<I", data, 8)[0] == len(data)
    json_length, = struct.unpack_from("<I", data, 12)
    bin_length, = struct.unpack_from("<I", data, 20 + json_length)
    return data[20:20 + json_length].decode().rstrip(" "), data[28 + json_length:28 + json_length + bin_length]


def age(jobs, outputs, days):
    """Make every stored result and finished job record `days` old, as time would."""
    then = time.time() - days * 86400
    for record_file in (outputs / RESULTS).glob("*/*/.result.json"):
        os.utime(record_file, (then, then))
    for record in jobs.queue.records():
        if record["state"] not in ("queued", "running"):
            jobs.queue.save({**record, "finished_at": then})


def test_old_versions_results_and_records_are_pruned_and_what_is_published_is_kept(spool, capsys):
    jobs = open_jobs(spool)
    outputs = spool / "outputs"
    take = write_take(spool, "T0001", 3.0)
    first = run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
    old_result = next((outputs / RESULTS).glob("*/*"))
    old_bytes = sum(p.stat().st_size for p in old_result.iterdir())
    # Re-recorded: new outputs, and the old version's result left in the store.
    longer = write_take(spool, "T0009", 5.0, source=3)
    os.replace(longer.with_suffix(".json"), take.with_suffix(".json"))
    os.replace(longer, take)
    second = run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
    # A take deleted with its outputs, and a take whose job is still queued.
    gone = write_take(spool, "T0002", 3.0, source=1)
    gone_job = run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(gone))[0]))
    gone_result = outputs / RESULTS / gone_job["fingerprints"][0] / gone_job["key"]
    gone_bytes = sum(p.stat().st_size for p in gone_result.iterdir())
    for path in (gone, gone.with_suffix(".json"), *(outputs / DAY / "T0002").iterdir()):
        path.unlink()
    (outputs / DAY / "T0002").rmdir()
    waiting = submit(jobs, new_take_jobs(jobs, jobs.spool.ref(write_take(spool, "T0003", 3.0)))[0])
    assert len(list((outputs / RESULTS).glob("*/*"))) == 3

    assert not prune(jobs)                  # all of it younger than 30 days
    age(jobs, outputs, 31)
    pruned = prune(jobs)
    assert sorted(pruned.records) == sorted([first["id"], gone_job["id"]])
    assert len(pruned.results) == 2 and pruned.freed_bytes == old_bytes + gone_bytes
    assert not old_result.exists()
    [kept] = (outputs / RESULTS).glob("*/*")
    assert kept.parent.name == second["fingerprints"][0]
    assert main(["verify-outputs", "--spool", str(spool)]) == 0      # the spool's outputs/
    assert {r["id"] for r in jobs.queue.records()} == {second["id"], waiting}
    # The worker does it on its own; the command on demand, and says what it did.
    assert main(["jobs", "prune", "--spool", str(spool)]) == 0
    assert "pruned 0 stored results (0.0 MB freed), 0 job records" in capsys.readouterr().out


def test_a_take_deleted_while_its_job_publishes_leaves_no_outputs(spool, monkeypatch):
    from kiosk_mocap.jobs import take_deleted
    from kiosk_mocap.jobs.kinds import KINDS
    take = write_take(spool, "T0001", 3.0)
    jobs = open_jobs(spool)
    job_id = submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0])
    convert = KINDS["convert"]
    deleted = {}

    def build_then_delete(takes, take_id, settings, folder):
        convert.build(takes, take_id, settings, folder)
        # The take is deleted (as the capture service's delete does) once the job has read it,
        # before the job stores and publishes its result.
        take.unlink()
        take.with_suffix(".json").unlink()
        deleted.update(take_deleted(None, spool, take))

    monkeypatch.setitem(KINDS, "convert", type(convert)(**{**convert.__dict__, "build": build_then_delete}))
    record = run_job(jobs, job_id)
    assert deleted == {"cancelled": [job_id], "removed": []}
    assert record["state"] == "cancelled"
    assert not (spool / "outputs" / DAY).exists()
    assert not list((spool / "outputs" / RESULTS).glob("*/*"))
