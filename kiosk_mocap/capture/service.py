"""The capture service: owns the sensor, tracks every frame, records takes, serves viewers.

Threads:
- capture: reads depth frames, tracks them, runs the states and the recording, and applies
  the commands that change them (`submit` hands one over and gets a Future back), so states
  have a single writer; it also re-opens the sensor after an unplug;
- control: the asyncio socket server (`server`), which answers what needs no capture state
  (status, takes, delete) itself;
- finish: closes a take (fsync, sidecar), discards a short one, hands a kept one to the job
  queue's hook, and tells the capture thread it is done; capture goes on meanwhile.

States: waiting (nobody tracked), ready (a person tracked), countdown, recording, stopping (a
take being closed), sensor-lost, error (the disk is full). Each change is one log line.
"""

from __future__ import annotations

import concurrent.futures
import logging
import math
import os
import queue
import threading
import time
from collections import deque
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__
from ..sensor.kinect import Kinect, NoKinect
from ..sensor.motor import MotorUnavailable
from ..sensor.select import SensorChoice
from ..sensor.stream import StreamEnded
from ..sensor.transport import DeviceGone, UsbError
from . import protocol as P
from .auto import AreaLimits, AutoTrigger
from .catalogue import delete_take, list_takes
from .cputime import thread_cpu_s
from .events import describe_person, state_event, take_event
from .notify import Watchdog, sd_notify
from .recording import DiskFull, Recording
from .recovery import recover_takes
from .server import Access, ControlServer, bind_control_socket
from .settings import CaptureSettings
from .spool import Spool
from .take import sensor_meta

log = logging.getLogger("kiosk_mocap.capture")

READ_TIMEOUT_S = 0.7          # no frame for this long: the sensor is lost (the issue: 1 s)
REOPEN_EVERY_S = 0.25
MAX_COUNTDOWN_S = 60.0
PERSON_FLAG_S = 1.0           # how long "lost"/"switched" stay up for viewers to see
LATENCIES = 4096              # frames of timing kept for status (the benchmark reads them)
HALF_FRAME_S = 0.5 / 30

TakeHook = Callable[[Path], None]


class CaptureService:
    def __init__(self, sensor: SensorChoice, spool: str | os.PathLike,
                 socket_path: str | os.PathLike, settings: CaptureSettings | None = None, *,
                 on_take_finished: TakeHook | None = None, config=None, model=None):
        self.sensor = sensor
        self.settings = settings or CaptureSettings()
        self.spool = Spool(spool)
        self.socket_path = Path(socket_path)
        self.on_take_finished = on_take_finished
        self.config = config
        self._model = model
        self.auto = self.settings.auto
        self._trigger = AutoTrigger(AreaLimits(self.settings.auto_min_distance_m,
                                               self.settings.auto_max_distance_m),
                                    self.settings.auto_hold_s)
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._stopping = threading.Event()
        self._stopped = threading.Event()
        self._thread: threading.Thread | None = None
        self.server: ControlServer | None = None
        self.watchdog = Watchdog()
        self.started_at = time.monotonic()
        self.error: BaseException | None = None       # what stopped the capture thread
        # capture state (written by the capture thread only)
        self.state = "sensor-lost"
        self.message = "opening the sensor"
        self.seq = 0
        self.kinect: Kinect | None = None
        self.tracker = None
        self.recording: Recording | None = None
        self._countdown_until: float | None = None
        self._countdown_auto = False
        self._duration_s: float | None = None
        self._take_person = 0
        self._take_auto = False
        self._take_drops0 = 0
        self._finishing: threading.Thread | None = None
        self._rearm_person = 0          # auto mode waits for this person to leave first
        self._person = 0
        self._person_flags = {"lost": -math.inf, "switched": -math.inf}
        self._dropped_before = 0        # frames dropped by streams before the current one
        self._stream = None
        self.frames = 0
        self.fps = 0.0
        self._last_arrival: float | None = None
        self._free_bytes = 0
        self._free_checked = -math.inf
        self.latencies = deque(maxlen=LATENCIES)       # arrival -> written, seconds
        self.track_times = deque(maxlen=LATENCIES)     # the tracker alone, seconds
        self._latest: dict | None = None
        self.last_take: dict | None = None
        self._ready_sent = False

    # -- lifetime ----------------------------------------------------------------------------
    def start(self) -> None:
        """Take the spool and the socket, recover cut takes, start capturing and serving."""
        self.spool.open()
        try:
            access = Access(self.settings.socket_group)
            sock = bind_control_socket(self.socket_path, access)
        except BaseException:
            self.spool.close()
            raise
        self.server = ControlServer(self, sock, access, self.socket_path)
        try:
            if self._model is None:
                from ..tracking.model import TrackerModel
                self._model = TrackerModel.load()
            # the tracker's compiled code and walk tables, before READY and before the
            # first frame, not when the sensor comes (`TrackerModel.warm_up`)
            self._model.warm_up()
            for event in recover_takes(self.spool):
                self._hand_on(event)
            self._free_bytes = self.spool.free_bytes()
            self.server.start()
        except BaseException:
            self.server.stop()
            self.spool.close()
            raise
        self._thread = threading.Thread(target=self._run, name="capture", daemon=True)
        self._thread.start()
        log.info("serving on %s, takes under %s, sensor: %s", self.socket_path,
                 self.spool.takes, self.sensor.description)

    def stop(self, timeout_s: float = 10.0) -> None:
        """Close a take being recorded (kept and handed on), release the sensor and socket."""
        sd_notify("STOPPING=1")
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        if self.server is not None:
            self.server.stop()
        self.spool.close()
        self._stopped.set()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Until the capture thread ends (stop(), or a failure it could not recover from)."""
        if self._thread is None:
            return True
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def __enter__(self) -> "CaptureService":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- requests (from the control thread) ---------------------------------------------------
    def submit(self, cmd: str, args: dict) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        if self._stopping.is_set():
            future.set_exception(P.ProtocolError(P.SHUTTING_DOWN, "the service is stopping"))
        else:
            self._commands.put((cmd, args, future))
        return future

    def status(self) -> dict:
        event = self._latest or {}
        stream = self._stream           # the capture thread may let go of it meanwhile
        lat = np.array(self.latencies) * 1000 if self.latencies else np.zeros(1)
        trk = np.array(self.track_times) * 1000 if self.track_times else np.zeros(1)
        return {
            "state": self.state, "message": self.message, "version": __version__,
            "pid": os.getpid(), "sensor": self.sensor.description,
            "spool": str(self.spool.root), "socket": str(self.socket_path),
            "auto": self.auto, "take": event.get("take"), "fps": round(self.fps, 2),
            "frames": self.frames, "dropped_frames": event.get("dropped_frames", 0),
            "free_bytes": self._free_bytes,
            "viewers": self.server.viewers if self.server else 0,
            "uptime_s": round(time.monotonic() - self.started_at, 1),
            "last_take": self.last_take,
            "settings": {"countdown_s": self.settings.countdown_s,
                         "min_take_s": self.settings.min_take_s,
                         "max_take_s": self.settings.max_take_s,
                         "free_space_floor_mb": self.settings.free_space_floor_mb},
            "timing": {"frames": len(self.latencies),
                       "latency_ms_median": round(float(np.median(lat)), 2),
                       "latency_ms_p99": round(float(np.percentile(lat, 99)), 2),
                       "track_ms_median": round(float(np.median(trk)), 2)},
            "cpu_s": {"threads": {name: round(s, 2) for name, s in thread_cpu_s().items()},
                      "usb_reassembly": round(stream.snapshot().reassembly_cpu_s, 2)
                      if stream is not None else 0.0},
        }

    def latest_event(self) -> dict | None:
        return self._latest

    def list_takes(self) -> dict:
        current = self.recording.files.id if self.recording is not None else None
        return {"takes": list_takes(self.spool, current, self.config)}

    def delete_take(self, take_id: str) -> dict:
        current = self.recording.files.id if self.recording is not None else None
        deleted = delete_take(self.spool, take_id, current)
        # Its published outputs go too, and its queued jobs are cancelled (docs/jobs.md).
        try:
            from ..jobs import take_deleted
            deleted.update(take_deleted(self.config, self.spool.root, self.spool.root / deleted["path"]))
        except ImportError:
            pass
        except Exception as exc:        # the take is gone all the same; say what was not
            log.warning("take %s deleted, but not its outputs and jobs: %s", take_id, exc)
        return deleted

    # -- the capture thread ---------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stopping.is_set():
                if self._open_sensor():
                    self._stream_frames()
                else:
                    self._idle(REOPEN_EVERY_S)
            if self.recording is not None:
                self._finish("the service was stopped")
            self._wait_for_finish()
        except BaseException as exc:       # a bug: keep what was recorded, then say so
            self.error = exc
            log.exception("the capture loop failed")
            self._set_state("error", f"the capture loop failed: {exc}")
            if self.recording is not None:
                self._finish("the service failed")
            self._wait_for_finish()
        finally:
            self._close_sensor()

    def _open_sensor(self) -> bool:
        from ..tracking.tracker import Tracker
        try:
            self.kinect = self.sensor.open()
        except (NoKinect, DeviceGone, UsbError) as exc:
            self._set_state("sensor-lost", f"no sensor: {exc.message}; waiting for it")
            return False
        self.tracker = Tracker(self.kinect.intrinsics, self._model,
                               smoothing=self.settings.smoothing,
                               budget_ms=self.settings.tracker_budget_ms)
        self._trigger.reset()
        self._person = 0
        return True

    def _close_sensor(self) -> None:
        if self._stream is not None:
            self._dropped_before += self._stream_drops()
            self._stream = None
        if self.kinect is not None:
            self.kinect.close()
            self.kinect = None

    def _stream_drops(self) -> int:
        c = self._stream.snapshot()
        return c.dropped_frames + c.overflow_frames

    def _stream_frames(self) -> None:
        try:
            self._stream = self.kinect.start_depth(when_full="drop")
        except (DeviceGone, UsbError) as exc:
            self._lost(exc.message)
            return
        self._set_state("waiting", "nobody in view")
        with self._stream as stream:
            while not self._stopping.is_set():
                self._apply_commands()
                try:
                    frame = stream.read(timeout=READ_TIMEOUT_S)
                except (DeviceGone, StreamEnded, UsbError) as exc:
                    self._lost(exc.message)
                    return
                self._on_frame(frame)
            if self.recording is not None:
                self._finish("the service was stopped")
        self._close_sensor()

    def _lost(self, why: str) -> None:
        if self.recording is not None:
            self._finish("the sensor was lost (unplugged or stopped sending)")
        self._countdown_until = None
        self._close_sensor()
        self._set_state("sensor-lost", f"the sensor is gone ({why}); waiting for it to come "
                                       "back")

    def _idle(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while not self._stopping.is_set() and time.monotonic() < deadline:
            self._apply_commands(timeout=min(0.05, seconds))
        self._publish(None, time.monotonic())
        self.watchdog.ping()            # waiting for the sensor on purpose, not hung

    def _on_frame(self, frame) -> None:
        arrived = frame.arrived_s or time.monotonic()
        t0 = time.monotonic()
        tracked = self.tracker.update(frame.mm, frame.time_s)
        now = time.monotonic()
        self.track_times.append(now - t0)
        self.frames += 1
        if self._last_arrival is not None:
            gap = max(arrived - self._last_arrival, 1e-3)
            self.fps = 1 / gap if self.fps == 0 else 0.9 * self.fps + 0.1 / gap
        self._last_arrival = arrived
        self._follow_person(tracked.tracked, now)
        self._trigger.observe(now, tracked.tracked, tracked.smoothed, tracked.states)
        if self.recording is not None:
            self._record_frame(frame, tracked, now)
        self.latencies.append(time.monotonic() - arrived)
        self._step(now, tracked)
        self._check_space(now)
        self._publish(tracked, now)
        self.watchdog.ping()
        self._announce_ready()

    def _follow_person(self, person: int, now: float) -> None:
        if person != self._person:
            if person == 0:
                self._person_flags["lost"] = now
            elif self._person != 0:
                self._person_flags["switched"] = now
            self._person = person

    def _record_frame(self, frame, tracked, now: float) -> None:
        rec = self.recording
        if tracked.tracked not in (0, self._take_person):
            # someone else: takes by different people never merge
            self._finish("another person was tracked")
            return
        limit = min(self.settings.max_take_s, self._duration_s or math.inf)
        reached = ("the requested duration was reached"
                   if self._duration_s and self._duration_s <= self.settings.max_take_s else
                   f"the maximum take length ({self.settings.max_take_s:g} s) was reached")
        t = rec.time_of(frame.time_s)
        if t > limit + HALF_FRAME_S:          # frames were dropped across the end
            self._finish(reached, full_length=True)
            return
        try:
            rec.append(frame.time_s, tracked.smoothed, tracked.states)
        except DiskFull:
            self._finish_disk_full()
            return
        if t >= limit - HALF_FRAME_S:
            self._finish(reached, full_length=True)
        elif self._take_auto and self._trigger.left(now):
            self._finish("the person left")

    def _step(self, now: float, tracked) -> None:
        """States that follow from the frame: waiting/ready, the countdown, auto mode."""
        person = tracked.tracked
        if self.state in ("waiting", "ready"):
            if person and self.state == "waiting":
                self._set_state("ready", "a person is tracked")
            elif not person and self.state == "ready":
                self._set_state("waiting", "nobody in view")
            if self._rearm_person and self._trigger.left(now):
                self._rearm_person = 0          # the last auto take's person has gone
            if self.auto and person:
                if (person != self._rearm_person and self._trigger.holding_still(now)
                        and self._space_ok()):
                    self._begin_countdown(self.settings.countdown_s, None, auto=True)
        elif self.state == "countdown":
            if self._countdown_auto and self._trigger.left(now):
                self._end_countdown("the person left during the countdown")
            elif now >= self._countdown_until:
                if person:
                    self._start_recording(person)
                else:
                    self._end_countdown("nobody was in view when the countdown ended; "
                                        "not recording")

    # -- states -------------------------------------------------------------------------------
    def _set_state(self, state: str, message: str) -> None:
        if state == self.state and message == self.message:
            return
        take = self.recording.files.id if self.recording is not None else None
        self.state, self.message = state, message
        log.info("%s: %s%s", state, message, f" [{take}]" if take else "")
        if state in ("waiting", "ready", "recording", "sensor-lost", "error"):
            sd_notify(f"STATUS={state}: {message}")
        if state == "sensor-lost":
            self._announce_ready()

    def _announce_ready(self) -> None:
        # Ready once the first frame is tracked, or once it is known that no sensor is there:
        # the socket answers either way (ctl, the app and doctor can say what is wrong), and a
        # kiosk booted without its Kinect must not be restarted by systemd every
        # TimeoutStartSec while it waits for one.
        if not self._ready_sent:
            self._ready_sent = sd_notify("READY=1")

    def _begin_countdown(self, countdown_s: float, duration_s: float | None,
                         auto: bool = False) -> None:
        self._countdown_until = time.monotonic() + countdown_s
        self._countdown_auto = auto
        self._duration_s = duration_s
        self._set_state("countdown", f"recording in {countdown_s:g} s"
                        + (" (auto: a person is holding still)" if auto else ""))

    def _end_countdown(self, why: str) -> None:
        self._countdown_until = None
        self._set_state("ready" if self._person else "waiting", why)

    def _space_ok(self) -> bool:
        return self._free_bytes >= self.settings.free_space_floor_bytes

    def _check_space(self, now: float, force: bool = False) -> None:
        if force or now - self._free_checked >= 1.0:
            self._free_checked = now
            self._free_bytes = self.spool.free_bytes()
            if self.state == "error" and self._space_ok() and self.spool.keep_reserve():
                self._set_state("ready" if self._person else "waiting",
                                "there is room on the disk again")

    def _start_recording(self, person: int) -> None:
        self._countdown_until = None
        files = self.spool.new_take()
        meta = {"sensor": sensor_meta(self.kinect),
                "capture": {"id": files.id, "auto": self._countdown_auto, "person": person,
                            "sensor": self.sensor.description, "recovered": False}}
        if self.kinect.motor_available:
            try:
                meta["gravity"] = [float(g) for g in self.kinect.gravity()]
            except (MotorUnavailable, UsbError):
                pass
        try:
            self.recording = Recording(self.spool, files, meta)
        except DiskFull:
            self._set_state("error", "the disk is full: cannot start a take; free some space")
            return
        self._take_auto = self._countdown_auto
        self._take_person = person
        self._take_drops0 = self._dropped_before + self._stream_drops()
        self._set_state("recording", f"recording {files.id}")

    def _finish(self, reason: str, discard: bool = False, full_length: bool = False) -> None:
        """Hand the take to the finish thread; the state is `stopping` until it is done.
        full_length: it ran as long as it was meant to (never "too short", even when dropped
        frames at its end make it a little shorter)."""
        rec, self.recording = self.recording, None
        rec.meta["dropped_frames"] = self._dropped_before + self._stream_drops() \
            - self._take_drops0 if self._stream is not None else 0
        too_short = rec.duration_s < self.settings.min_take_s and not full_length
        if too_short and not discard:
            discard = True
            reason = (f"{reason}; shorter than the minimum take ({rec.duration_s:.1f} s of "
                      f"{self.settings.min_take_s:g} s), so it was discarded")
        if self._take_auto:
            self._rearm_person = self._take_person
        rec.meta["capture"].update(end=reason, tracked_share=round(rec.tracked_share, 4))
        self._set_state("stopping", f"closing {rec.files.id}: {reason}")
        self._wait_for_finish()
        self._finishing = threading.Thread(target=self._close_take, args=(rec, reason, discard),
                                           name=f"finish {rec.files.id}", daemon=True)
        self._finishing.start()

    def _finish_disk_full(self) -> None:
        rec, self.recording = self.recording, None
        rec.meta["capture"].update(end="the disk filled up",
                                   tracked_share=round(rec.tracked_share, 4))
        kept = rec.close_cut()
        rel = self.spool.relative(rec.files.xml)
        if kept:
            event = take_event(self.spool, rec, "finished", "the disk filled up; the take so far "
                                                      "was kept")
            self._hand_on(event)
        else:
            self._hand_on(take_event(self.spool, rec, "discarded", "the disk filled up before the "
                                                             "first frame was written"))
        self._check_space(time.monotonic(), force=True)
        self._set_state("error", f"the disk is full ({self._free_bytes >> 20} MB free): "
                                 f"{rec.files.id} was cut there and kept ({rel}); free some "
                                 "space to record again")

    def _wait_for_finish(self) -> None:
        if self._finishing is not None:
            self._finishing.join()
            self._finishing = None

    def _close_take(self, rec: Recording, reason: str, discard: bool) -> None:
        try:
            if discard:
                rec.discard()
                event = take_event(self.spool, rec, "discarded", reason)
            else:
                try:
                    rec.close()
                except DiskFull:
                    rec.close_cut()
                event = take_event(self.spool, rec, "finished", reason)
            self._hand_on(event)
        except Exception as exc:
            log.exception("closing take %s failed", rec.files.id)
            event = take_event(self.spool, rec, "failed", f"closing it failed: {exc}")
        self._commands.put(("_finished", event, None))

    def _hand_on(self, event: dict) -> None:
        """Log a take's end, tell the viewers, and give a kept one to the job queue's hook."""
        self.last_take = event
        log.info("take %s %s: %s (%s)", event["id"], event["status"], event["reason"],
                 event["path"])
        if self.server is not None:
            self.server.publish_take(event)
        if event["status"] in ("finished", "recovered") and self.on_take_finished is not None:
            try:
                self.on_take_finished(self.spool.root / event["path"])
            except Exception as exc:
                log.error("take %s: handing it to the job queue failed: %s", event["id"], exc)

    # -- commands (in the capture thread) -----------------------------------------------------
    def _apply_commands(self, timeout: float = 0.0) -> None:
        while True:
            try:
                cmd, args, future = self._commands.get(timeout=timeout) if timeout \
                    else self._commands.get_nowait()
            except queue.Empty:
                return
            timeout = 0.0
            if cmd == "_finished":
                if self.state == "stopping":
                    self._set_state("ready" if self._person else "waiting",
                                    f"{args['id']} {args['status']}")
                continue
            try:
                future.set_result(getattr(self, "_cmd_" + cmd)(**args))
            except P.ProtocolError as exc:
                future.set_exception(exc)
            except Exception as exc:
                log.exception("command %s failed", cmd)
                future.set_exception(P.ProtocolError(P.INTERNAL, f"{cmd} failed: {exc}"))

    def _cmd_record(self, countdown_s=None, duration_s=None) -> dict:
        countdown = self.settings.countdown_s if countdown_s is None else float(countdown_s)
        if not 0 <= countdown <= MAX_COUNTDOWN_S:
            raise P.ProtocolError(P.BAD_ARGS, f"countdown_s must be 0..{MAX_COUNTDOWN_S:g}")
        if duration_s is not None and not 0 < duration_s <= self.settings.max_take_s:
            raise P.ProtocolError(P.BAD_ARGS, f"duration_s must be above 0 and at most the "
                                              f"maximum take, {self.settings.max_take_s:g} s")
        if self.state == "sensor-lost":
            raise P.ProtocolError(P.SENSOR_LOST, f"cannot record: {self.message}")
        if self.state in ("countdown", "recording", "stopping"):
            raise P.ProtocolError(P.BUSY, f"cannot record: already {self.state}")
        self._check_space(time.monotonic(), force=True)
        if self.state == "error":
            raise P.ProtocolError(P.LOW_DISK_SPACE, f"cannot record: {self.message}")
        if not self._space_ok():
            raise P.ProtocolError(P.LOW_DISK_SPACE, (
                f"cannot record: {self._free_bytes >> 20} MB free on the spool's disk, below "
                f"the floor of {self.settings.free_space_floor_mb:g} MB; free some space"))
        if not self._person:
            raise P.ProtocolError(P.NO_SKELETON, "cannot record: nobody is tracked; step in "
                                                 "front of the sensor until the state is ready")
        self._begin_countdown(countdown, None if duration_s is None else float(duration_s))
        return {"countdown_s": countdown, "duration_s": duration_s}

    def _cmd_stop(self) -> dict:
        if self.state == "countdown":
            self._end_countdown("the countdown was stopped")
            return {"stopped": "countdown"}
        if self.recording is None:
            raise P.ProtocolError(P.NOT_RECORDING, f"nothing to stop: the state is {self.state}")
        take = self.recording.files.id
        self._finish("stopped on request")
        return {"stopped": "recording", "id": take}

    def _cmd_cancel(self) -> dict:
        if self.state == "countdown":
            self._end_countdown("the countdown was cancelled")
            return {"cancelled": "countdown"}
        if self.recording is None:
            raise P.ProtocolError(P.NOT_RECORDING, f"nothing to cancel: the state is "
                                                   f"{self.state}")
        take = self.recording.files.id
        self._finish("cancelled on request", discard=True)
        return {"cancelled": "recording", "id": take}

    def _cmd_auto(self, on: bool) -> dict:
        if on != self.auto:
            self.auto = on
            self._rearm_person = 0
            log.info("auto mode %s", "on" if on else "off")
        return {"auto": self.auto}

    def _cmd_tilt(self, degrees: float) -> dict:
        if self.kinect is None:
            raise P.ProtocolError(P.SENSOR_LOST, "cannot tilt: the sensor is not connected")
        try:
            angle = self.kinect.set_tilt(degrees)
        except MotorUnavailable as exc:
            raise P.ProtocolError(P.TILT_UNAVAILABLE, exc.message) from None
        except UsbError as exc:
            raise P.ProtocolError(P.TILT_UNAVAILABLE, f"the motor did not answer: "
                                                      f"{exc.message}") from None
        return {"degrees": angle}

    # -- what viewers see ---------------------------------------------------------------------
    def _publish(self, tracked, now: float) -> None:
        self.seq += 1
        rec = self.recording
        take = None if rec is None else {"id": rec.files.id, "elapsed_s": round(rec.duration_s, 2),
                                         "frames": rec.frames}
        drops = self._dropped_before + (self._stream_drops() if self._stream is not None else 0)
        countdown = None if self._countdown_until is None else \
            max(0.0, self._countdown_until - now)
        event = state_event(self.seq, now, self.state, self.message, countdown, take, self.fps,
                            drops, self.auto, self._free_bytes)
        viewers = self.server is not None and self.server.viewers > 0
        if tracked is not None:
            flags = {k: now - t < PERSON_FLAG_S for k, t in self._person_flags.items()}
            # the picture only when someone is there to draw it
            describe_person(event, tracked, flags, self.tracker.intrinsics, picture=viewers)
        self._latest = event
        if viewers:
            self.server.publish_state(event)
