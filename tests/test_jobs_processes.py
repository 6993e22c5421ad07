"""The job queue with real processes: a recorder-like producer, worker processes that are
killed for real, two workers racing, and a real redis-server with workers on two mount points."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats.kinect_xml import read_take
from kiosk_mocap.jobs.plan import Jobs, live_state
from kiosk_mocap.jobs.publish import MANIFEST, RESULTS

from jobs_support import DAY, Workers, environment, kiosk, redis_server, wait_for, write_take

TESTS = Path(__file__).resolve().parent


@pytest.fixture
def setup(tmp_path, monkeypatch):
    config = tmp_path / "config.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik", "kinect"]\n')
    env = environment(tmp_path, config)
    for name in ("XDG_STATE_HOME", "KIOSK_MOCAP_CONFIG"):     # this process reads the ledger too
        monkeypatch.setenv(name, env[name])
    workers = Workers(env, tmp_path)
    spool = tmp_path / "spool"
    spool.mkdir()
    try:
        yield spool, env, workers
    finally:
        workers.stop_all()


def ledger(env, spool):
    """The ledger as `jobs --json` shows it (read here: a poll must be quicker than a job)."""
    jobs = Jobs.open(spool=spool, config_path=env["KIOSK_MOCAP_CONFIG"])
    beats = jobs.queue.job_beats()
    return {r["id"]: {**r, "state": live_state(jobs, r, beats)} for r in jobs.queue.records()}


def produce(env, spool, takes):
    """What the capture service does: record a take, close it, hand it to the queue."""
    script = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        sys.path.insert(0, {str(TESTS)!r})
        from jobs_support import write_take
        from kiosk_mocap.jobs import take_finished
        spool = Path({str(spool)!r})
        for i, (name, seconds) in enumerate({takes!r}):
            path = write_take(spool, name, seconds, source=i)
            print(*take_finished(None, spool, path))
    """)
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def expected_bvh(take: Path, profile: str, tmp: Path) -> bytes:
    """The BVH of an uninterrupted, direct conversion, in this process."""
    out = tmp / f"expected-{take.stem}-{profile}.bvh"
    convert_take(read_take(take), out, profile=profile, source=str(take))
    return out.read_bytes()


def published(spool: Path, take_id: str) -> dict | None:
    try:
        return json.loads((spool / "outputs" / DAY / take_id / MANIFEST).read_text())
    except FileNotFoundError:
        return None


def test_a_producer_and_two_workers_on_the_sqlite_queue(setup, tmp_path):
    spool, env, workers = setup
    workers.start(spool)
    workers.start(spool)
    workers.wait_taking_jobs()
    takes = [(f"T{i:04d}", 2.0 + i % 3) for i in range(1, 7)]
    ids = produce(env, spool, takes)
    assert len(ids) == len(takes)
    wait_for(lambda: all(published(spool, t) for t, _ in takes), 60, "every take published")
    try:
        wait_for(lambda: all(j["state"] == "done" for j in ledger(env, spool).values()), 20, "jobs done")
    except AssertionError:
        print("LEDGER", [(j["id"], j["state"], j.get("error")) for j in ledger(env, spool).values()])
        print(workers.log(0), workers.log(1))
        raise
    assert sorted(ledger(env, spool)) == sorted(ids)
    # Both workers took jobs, and each folder holds exactly one result, as a direct conversion.
    ran = [workers.log(i).count("job T") for i in range(2)]
    assert all(n > 0 for n in ran), ran
    for take_id, _ in takes:
        take = spool / "takes" / DAY / f"{take_id}.xml"
        folder = spool / "outputs" / DAY / take_id
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            [MANIFEST, f"{take_id}.humanik.bvh", f"{take_id}.kinect.bvh"])
        assert (folder / f"{take_id}.kinect.bvh").read_bytes() == expected_bvh(take, "kinect", tmp_path)
    assert kiosk(env, "verify-outputs", spool / "outputs").returncode == 0
    listed = kiosk(env, "jobs", "--json", "--spool", spool)
    assert {j["id"] for j in json.loads(listed.stdout)["jobs"]} == set(ids)
    assert len(json.loads(listed.stdout)["workers"]) == 2


def test_a_worker_killed_mid_job_loses_nothing_and_the_result_is_published_once(setup, tmp_path):
    spool, env, workers = setup
    take = write_take(spool, "T0001", 45.0)     # long enough to catch its job running
    job_id = kiosk(env, "enqueue", "convert", take, "--spool", spool).stdout.split()[-1]
    first = workers.start(spool)
    wait_for(lambda: ledger(env, spool)[job_id]["state"] == "running", 30, "the job to start")
    workers.kill(first)                     # SIGKILL to the worker and its job process
    # The job process dies with its worker (the kernel may take a moment to finish it off).
    wait_for(lambda: ledger(env, spool)[job_id]["state"] == "running (worker gone)", 10,
             "the job's process to be gone")
    assert published(spool, "T0001") is None
    # The huey message went with the consumer: without the reconciler nothing would run it.
    workers.start(spool)
    wait_for(lambda: published(spool, "T0001"), 60, "the job to run again and publish")
    wait_for(lambda: ledger(env, spool)[job_id]["state"] == "done", 20, "the job done")
    assert ledger(env, spool)[job_id]["attempts"] == 2
    assert "queued again" in workers.log(1)
    folder = spool / "outputs" / DAY / "T0001"
    for profile in ("humanik", "kinect"):
        assert (folder / f"T0001.{profile}.bvh").read_bytes() == expected_bvh(take, profile, tmp_path)
    # One result, one folder, nothing half-built left behind.
    assert len(list((spool / "outputs" / RESULTS).glob("*/*"))) == 1
    assert sorted(p.name for p in (spool / "outputs" / DAY).iterdir()) == ["T0001"]
    assert not list((spool / "outputs").rglob("*.tmp"))
    assert kiosk(env, "verify-outputs", folder).returncode == 0


def test_two_workers_racing_on_the_same_job_publish_one_result(setup, tmp_path):
    spool, env, workers = setup
    take = write_take(spool, "T0001", 30.0)
    workers.start(spool, "--no-reconcile")
    workers.start(spool, "--no-reconcile")
    workers.wait_taking_jobs()
    # The job's message twice, as a reconciler that thought it lost would send it again: each
    # idle worker takes one, and both run the same job at once.
    script = textwrap.dedent(f"""
        from kiosk_mocap.jobs.plan import Jobs, plan, submit
        jobs = Jobs.open(spool={str(spool)!r})
        job_id = submit(jobs, plan(jobs, "convert", [jobs.spool.ref({str(take)!r})]))
        jobs.queue.send(jobs.queue.get(job_id))
        print(job_id)
    """)
    sent = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert sent.returncode == 0, sent.stderr
    job_id = sent.stdout.strip()
    wait_for(lambda: sum(workers.log(i).count(f"job {job_id} done") for i in range(2)) == 2, 60,
             "both runs")
    assert [workers.log(i).count(f"job {job_id} started") for i in range(2)] == [1, 1]
    folder = spool / "outputs" / DAY / "T0001"
    assert (folder / "T0001.humanik.bvh").read_bytes() == expected_bvh(take, "humanik", tmp_path)
    assert len(list((spool / "outputs" / RESULTS).glob("*/*"))) == 1
    assert sorted(p.name for p in (spool / "outputs" / DAY).iterdir()) == ["T0001"]
    assert kiosk(env, "verify-outputs", folder).returncode == 0
    assert ledger(env, spool)[job_id]["state"] == "done"


def test_redis_queue_with_two_workers_on_different_mount_points(tmp_path):
    with redis_server(tmp_path) as url:
        config = tmp_path / "redis.toml"
        config.write_text(f'[queue]\nurl = "{url}"\n[jobs]\non_new_take = ["convert"]\n'
                          'profiles = ["humanik"]\n')
        env = environment(tmp_path, config)
        # One folder, seen by two "machines" under different paths (as two NFS clients would).
        real = tmp_path / "share"
        real.mkdir()
        kiosk_a, kiosk_b = tmp_path / "mnt-a", tmp_path / "mnt-b"
        kiosk_a.symlink_to(real)
        kiosk_b.symlink_to(real)
        workers = Workers(env, tmp_path)
        try:
            # No SQLite anywhere: both state folders stay empty.
            workers.start(kiosk_a, env={**env, "XDG_STATE_HOME": str(tmp_path / "state-a")})
            workers.start(kiosk_b, env={**env, "XDG_STATE_HOME": str(tmp_path / "state-b")})
            workers.wait_taking_jobs()
            takes = [(f"T{i:04d}", 2.0) for i in range(1, 7)]
            ids = produce(env, kiosk_a, takes)
            wait_for(lambda: all(published(real, t) for t, _ in takes), 60, "every take published")
            records = ledger(env, kiosk_b)
            wait_for(lambda: all(j["state"] == "done" for j in ledger(env, kiosk_b).values()), 60,
                     "jobs done")
            assert sorted(records) == sorted(ids)
            assert all(r["takes"][0].startswith("takes/") for r in records.values())
            logs = [workers.log(i) for i in range(2)]
            assert all("done" in log for log in logs), logs
            for take_id, _ in takes:
                take = real / "takes" / DAY / f"{take_id}.xml"
                got = (real / "outputs" / DAY / take_id / f"{take_id}.humanik.bvh").read_bytes()
                assert got == expected_bvh(take, "humanik", tmp_path)
            assert not (tmp_path / "state-a" / "kiosk-mocap" / "queue.db").exists()
            assert kiosk(env, "verify-outputs", real / "outputs").returncode == 0
        finally:
            workers.stop_all()
        # Redis gone: a clear message, not a traceback.
    done = kiosk(env, "jobs", "--spool", real)
    assert done.returncode == 1
    assert "does not answer" in done.stderr and "Traceback" not in done.stderr


def test_a_worker_prunes_old_versions_results_on_its_own(tmp_path, monkeypatch):
    from kiosk_mocap.jobs.plan import new_take_jobs, submit
    from kiosk_mocap.jobs.runner import run_job
    from test_jobs_publish import age
    config = tmp_path / "keep.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik"]\nkeep_days = 1\n')
    env = environment(tmp_path, config)
    for name in ("XDG_STATE_HOME", "KIOSK_MOCAP_CONFIG"):
        monkeypatch.setenv(name, env[name])
    spool = tmp_path / "spool"
    take = write_take(spool, "T0001", 3.0)
    jobs = Jobs.open(spool=spool)
    run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
    longer = write_take(spool, "T0009", 5.0, source=3)
    longer.with_suffix(".json").replace(take.with_suffix(".json"))
    longer.replace(take)
    current = run_job(jobs, submit(jobs, new_take_jobs(jobs, jobs.spool.ref(take))[0]))
    age(jobs, spool / "outputs", 2)
    workers = Workers(env, tmp_path)
    try:
        workers.start(spool)
        wait_for(lambda: "pruned 1 stored result" in workers.log(0), 30, "the worker to prune")
    finally:
        workers.stop_all()
    assert [p.parent.name for p in (spool / "outputs" / RESULTS).glob("*/*")] == [current["fingerprints"][0]]
    assert kiosk(env, "verify-outputs", spool / "outputs").returncode == 0
