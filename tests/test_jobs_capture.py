"""From the sensor to the shared folder: the capture service records a take, hands it to the
queue through its hook, a worker converts it and publishes it, the service's `takes` reply
shows the job done, and `ctl delete` removes the take with its outputs. Real processes: `serve`
on a prerendered scene, `ctl`, `worker`."""

import json
from pathlib import Path

import pytest

from capture_helpers import PrimedCtl, Service, ctl, scene, wait_for as wait_for_event

from jobs_support import Workers, environment, kiosk, wait_for


def tracked_well(event) -> bool:
    return event["event"] == "state" and event["state"] == "ready" \
        and event["counts"]["tracked"] >= 10


def test_a_recorded_take_is_queued_converted_and_published(tmp_path, monkeypatch):
    config = tmp_path / "config.toml"
    config.write_text('[jobs]\non_new_take = ["convert"]\nprofiles = ["humanik"]\n')
    env = environment(tmp_path, config)
    for name in ("XDG_STATE_HOME", "KIOSK_MOCAP_CONFIG", "HOME"):
        monkeypatch.setenv(name, env[name])
    spool = tmp_path / "spool"
    spool.mkdir()
    service = Service(spool, f"replay:{scene()}")
    workers = Workers(env, tmp_path)
    try:
        service.wait_streaming()
        workers.start(spool)
        take_id = None
        for _ in range(4):
            command = PrimedCtl(service.socket, "record", "--countdown", "0", "--duration", "1.5")
            with service.client.subscribe(hz=30) as events:
                wait_for_event(events, tracked_well, what="a tracked person")
                done = command.go()
            if "nobody is tracked" not in done.stderr:
                assert done.returncode == 0, done.stderr + service.text()
                take_id = done.stdout.split()[0]
                break
        assert take_id, service.text()
        manifest = wait_for(lambda: next(iter(spool.glob(f"outputs/*/{take_id}/manifest.json")), None),
                            60, "the take's outputs")
        files = [f["path"] for f in json.loads(manifest.read_text())["files"]]
        assert files == [f"{take_id}.humanik.bvh"]
        # The hook logs once it has queued the take, which a quick worker may beat.
        wait_for(lambda: f"take {take_id} queued" in service.text(), 20, "the hook's log line")
        row = wait_for(lambda: next((t for t in service.client.takes() if t["id"] == take_id
                                     and t["jobs"].get("convert") == "done"), None),
                       20, "the takes reply to show the job done")
        assert manifest.parent.parent.name == row["date"]
        assert kiosk(env, "verify-outputs", manifest.parent).returncode == 0
        # Every `takes` reads the queue; a kiosk answers it for months: no connection is kept.
        descriptors = Path(f"/proc/{service.proc.pid}/fd")
        before = len(list(descriptors.iterdir()))
        for _ in range(20):
            service.client.takes()
        assert len(list(descriptors.iterdir())) <= before

        # Deleted with ctl: its published folder goes whole, its stored result with it, and a
        # job still queued for it is cancelled.
        workers.stop_all()
        take_xml = spool / row["path"]
        queued = kiosk(env, "enqueue", "report", take_xml, "--spool", spool).stdout.split()[-1]
        results = spool / "outputs" / ".results"
        assert list(results.glob("*/*"))
        deleted = ctl(service.socket, "--json", "delete", take_id)
        assert deleted.returncode == 0, deleted.stderr
        reply = json.loads(deleted.stdout)
        assert reply["cancelled"] == [queued]
        assert f"{row['date']}/{take_id}" in reply["removed"]
        assert not manifest.parent.exists() and not take_xml.exists()
        assert not list(results.glob("*/*"))
        assert not [p for p in (spool / "outputs").rglob("*") if take_id in p.name]
        listed = json.loads(kiosk(env, "jobs", "--json", "--spool", spool).stdout)["jobs"]
        assert {j["id"]: j["state"] for j in listed}[queued] == "cancelled"
        assert f"take takes/{row['date']}/{take_id}.xml deleted: 1 jobs cancelled" in service.text()
    finally:
        workers.stop_all()
        assert service.stop() == 0, service.text()
