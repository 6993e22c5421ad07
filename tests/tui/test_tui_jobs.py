"""c and i for real: the app against a real service and its real job queue (huey on SQLite),
with a real `kiosk-mocap worker` process started halfway, on takes of real Kinect motion."""

import asyncio
import signal

from jobs_support import DAY, Workers, write_take
from test_tui_app import SIZE, until

from kiosk_mocap.formats.kinect_xml import read_take
from kiosk_mocap.tui.app import MocapApp
from kiosk_mocap.tui.profile import PROFILES
from kiosk_mocap.tui.widgets.takes import TakeList


def test_c_and_i_queue_jobs_a_worker_runs_while_the_list_follows(service, tmp_path):
    # Two takes of MSRC-12 Kinect recordings, written as the recorder writes them.
    first = write_take(service.spool, "T0901", 1.5, source=0)
    write_take(service.spool, "T0902", 1.5, source=1)
    workers = Workers(service.env, tmp_path)

    async def scenario():
        app = MocapApp(service.socket, config=service.config, profile=PROFILES["default"])
        async with app.run_test(size=SIZE) as pilot:
            table = app.query_one(TakeList)
            await until(pilot, lambda: {"T0901", "T0902"} <= set(table.takes), 30, "the takes listed")
            jobs = lambda take_id: table.takes[take_id].jobs     # noqa: E731
            assert jobs("T0901") == {} and jobs("T0902") == {}
            # Nobody runs jobs yet, and the list can tell.
            await until(pilot, lambda: table.job_workers == 0, 20, "the worker count")
            # c on the first take: its convert job is queued, and waits.
            table.move_cursor(row=table.get_row_index("T0901"))
            table.focus()
            await pilot.press("c")
            await until(pilot, lambda: jobs("T0901").get("convert") == "queued", 20, "convert queued")
            assert "no job worker is running" in table.border_subtitle
            assert "queued job" in table.border_subtitle
            # i on both, marked with space: the joined take plays, and its job is queued.
            await pilot.press("space")
            table.move_cursor(row=table.get_row_index("T0902"))
            await pilot.press("space", "i")
            await until(pilot, lambda: app.playback is not None, 30, "the joined take playing")
            assert app.playback.name == "T0901 + T0902"
            played = len(app.playback.take.times)
            await until(pilot, lambda: jobs("T0901").get("interpolate") == "queued"
                        and jobs("T0902").get("interpolate") == "queued", 20, "interpolate queued")
            # A worker comes: the list follows the jobs to the end, and says it runs.
            workers.start(service.spool)
            await until(pilot, lambda: jobs("T0901").get("convert") == "done", 90,
                        f"convert done (worker log: {workers.log(0) if workers.procs else ''})")
            await until(pilot, lambda: jobs("T0901").get("interpolate") == "done"
                        and jobs("T0902").get("interpolate") == "done", 90, "interpolate done")
            await until(pilot, lambda: table.job_workers == 1, 20, "the worker seen")
            assert table.border_subtitle == "1 job worker running"
            # What the jobs made is there: the BVH in the take's published folder, the joined
            # take in the spool, as long as what the app played.
            published = service.spool / "outputs" / DAY / "T0901"
            assert (published / "manifest.json").is_file() and list(published.glob("T0901.*.bvh"))
            joined = first.parent / "T0901+T0902-slerp.xml"
            assert len(read_take(joined).times) == played
    try:
        asyncio.run(scenario())
    finally:
        for proc in workers.procs:
            workers.kill(proc, signal.SIGTERM)
