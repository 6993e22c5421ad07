"""The app: the thesis's MotionCapture window as a viewer and remote control of the service.

Main screen: the live view (silhouette and skeleton, or a played take from the orbit camera)
with the countdown over it, the status and joint panels beside it, the take list below, the
keys in the footer. Kiosk mode (`kiosk=True`): the live view full screen, a large countdown
and one instruction for the person in front of the sensor; no quit key, no command palette.
"""

from __future__ import annotations

import asyncio
import functools
import math
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.widgets import Footer, Header

from . import actions, partial
from .link import Link
from .messages import (CommandDone, CommandFailed, LinkDown, LinkUp, StateArrived, TakeEvent,
                       TakesArrived)
from .model import LiveState
from .orbit import Orbit
from .playback import Playback
from .profile import PROFILES, Profile
from .widgets.confirm import ConfirmScreen
from .widgets.countdown import Countdown
from .widgets.help import HelpScreen
from .widgets.instruction import Instruction, instruction
from .widgets.joints import JointStates
from .widgets.live import SKELETON, SPHERES, LiveView
from .widgets.status import StatusPanel
from .widgets.takes import TakeList

TAKES_EVERY_S = 2.0              # the take list (and its jobs) is asked for this often
# ... and the queue whether a worker runs, less often: that reads the queue's database, which
# costs the app more than the take list does (and a worker comes or goes seldom).
WORKERS_EVERY_S = 10.0
DONE_SHOWN_S = 8.0               # kiosk: "done: your take is T0042" stays up this long
TERMINAL_CHECK_S = 2.0           # how often a hangup without SIGHUP is looked for
ORBIT_STEP_DEG = 15.0
ZOOM_STEP = 1.25
# Keys the kiosk never obeys: nobody may quit it or open the palette at the sensor.
KIOSK_REFUSED = {"quit", "command_palette", "help_quit", "suspend_process", "delete", "play",
                 "interpolate", "convert"}


def _while_shown(handler):
    """For what the link and the timers call: while the app closes, its widgets are gone
    before the last messages are handled, and there is nothing left to show them on."""
    @functools.wraps(handler)
    def guarded(self, *args):
        try:
            return handler(self, *args)
        except NoMatches:
            return None
    return guarded


class MocapApp(App):
    CSS_PATH = "app.tcss"
    TITLE = "kiosk-mocap"

    BINDINGS = [
        Binding("r", "record", "Record/stop"),
        Binding("p", "play", "Play"),
        Binding("i", "interpolate", "Interpolate"),
        Binding("c", "convert", "Convert"),
        Binding("m", "toggle_style", "Model"),
        Binding("a", "auto", "Auto"),
        Binding("d", "delete", "Delete"),
        Binding("question_mark,f1", "help", "Help"),
        Binding("q", "quit", "Quit"),
        Binding("left,4", "orbit(-1, 0)", "Orbit", show=False, priority=True),
        Binding("right,6", "orbit(1, 0)", show=False, priority=True),
        Binding("up,8", "orbit(0, 1)", show=False, priority=True),
        Binding("down,2", "orbit(0, -1)", show=False, priority=True),
        Binding("pageup,plus", "zoom(-1)", "Zoom", show=False, priority=True),
        Binding("pagedown,minus", "zoom(1)", show=False, priority=True),
        Binding("5", "reset_view", show=False, priority=True),
    ]

    def __init__(self, socket_path: str | Path | None, *, spool: str | Path | None = None,
                 profile: Profile = PROFILES["default"], kiosk: bool = False,
                 vt_font: bool = False, clock: Callable[[], float] = time.monotonic,
                 config=None, banner: str | None = None, end_on_signals: bool = False,
                 on_terminal_gone: Callable[[], None] | None = None):
        self.kiosk = kiosk
        if kiosk:
            self.ENABLE_COMMAND_PALETTE = False
        super().__init__()
        partial.install()
        self.profile = profile
        self.vt_font = vt_font
        self.clock = clock
        self.spool = None if spool is None else Path(spool)
        self.banner = banner
        self.config = config
        self.end_on_signals = end_on_signals
        self.on_terminal_gone = on_terminal_gone
        self.link = None if socket_path is None else Link(socket_path, profile.live_hz, self.post_message)
        self.live: LiveState | None = None
        self.link_text = "connecting" if self.link else "not connected"
        self.playback: Playback | None = None
        self.done_take: tuple[str, float] | None = None
        self.last_error: str | None = None
        self.workers_counted_at = -math.inf
        if kiosk:
            self.add_class("kiosk")

    # Layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        if self.kiosk:
            with Vertical(id="kiosk-view"):
                with Vertical(id="view"):
                    yield LiveView(id="live")
                    yield Countdown(id="countdown", most_scale=6)
                yield Instruction(id="instruction")
            return
        yield Header()
        with Horizontal(id="top"):
            with Vertical(id="view"):
                yield LiveView(id="live")
                yield Countdown(id="countdown")
            with Vertical(id="side"):
                yield StatusPanel(id="status")
                yield JointStates(id="joints")
        yield TakeList(id="takes")
        yield Footer()

    def on_mount(self) -> None:
        if self.end_on_signals:
            # SIGTERM (systemd stops the kiosk) ends the app the normal way. A hangup (SSH
            # dropped, the terminal closed) cannot: Textual's output thread dies writing to the
            # dead terminal and its shutdown would wait on it for ever, so _terminal_gone ends
            # the process itself; a plain signal handler, since it must run even while the
            # loop is stuck. The terminal is also looked at every few seconds, for a hangup
            # that came without a SIGHUP.
            asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, self.exit, None,
                                                          128 + signal.SIGTERM)
            signal.signal(signal.SIGHUP, lambda *_: self._terminal_gone())
            self.set_interval(TERMINAL_CHECK_S, self._check_terminal)
        if self.banner:
            self.notify(self.banner, timeout=10)
        self._show_state()
        if self.link is not None:
            self.run_worker(self.link.run, thread=True, group="link", exclusive=True,
                            name="service link")
            if not self.kiosk:
                self.set_interval(TAKES_EVERY_S, self.refresh_takes)
        self.set_interval(1 / self.profile.live_hz, self._tick)

    def _check_terminal(self) -> None:
        try:
            os.get_terminal_size(sys.__stderr__.fileno())
        except OSError:                 # EIO: the terminal hung up
            self._terminal_gone()

    def _terminal_gone(self) -> None:
        if self.on_terminal_gone is not None:
            self.on_terminal_gone()     # an embedded service closes its take
        os._exit(128 + signal.SIGHUP)

    def on_unmount(self) -> None:
        if self.link is not None:
            self.link.close()

    # From the link -----------------------------------------------------------------------
    @_while_shown
    def on_link_up(self, message: LinkUp) -> None:
        self.link_text = "connected"
        spool = message.status.get("spool")
        if self.spool is None and spool:
            self.spool = Path(spool)
        self.refresh_takes()
        self._show_state()

    @_while_shown
    def on_link_down(self, message: LinkDown) -> None:
        self.link_text = f"reconnecting: {message.reason}"
        self.live = None
        self._show_state()

    @_while_shown
    def on_state_arrived(self, message: StateArrived) -> None:
        state = self.link.take_state() if self.link is not None else None
        if state is not None:
            self.apply_state(state)

    @_while_shown
    def on_take_event(self, message: TakeEvent) -> None:
        event = message.event
        if event.get("status") in ("finished", "recovered"):
            self.done_take = (str(event.get("id")), self.clock())
        if not self.kiosk:
            reason = f" ({event['reason']})" if event.get("reason") else ""
            self.notify(f"take {event.get('id')} {event.get('status')}{reason}")
        self.refresh_takes()

    @_while_shown
    def on_takes_arrived(self, message: TakesArrived) -> None:
        if not self.kiosk:
            self.query_one(TakeList).show_takes(message.takes)

    @_while_shown
    def on_command_done(self, message: CommandDone) -> None:
        if message.cmd == "delete":
            self.refresh_takes()

    def on_command_failed(self, message: CommandFailed) -> None:
        self.report(f"{message.cmd}: {message.message}")

    def report(self, text: str) -> None:
        """A problem the user should see (and the tests can read)."""
        self.last_error = text
        self.notify(text, severity="error", timeout=6)

    # Showing -----------------------------------------------------------------------------
    def apply_state(self, state: LiveState) -> None:
        """Show one state event (the link's newest, or a fixed one in tests)."""
        self.live = state
        self._show_state()

    def _show_state(self) -> None:
        state = self.live
        live_view = self.query_one(LiveView)
        if self.playback is None:
            live_view.show_live(state)
        self.query_one(Countdown).set_seconds(
            state.countdown_s if state is not None and state.state == "countdown" else None)
        if self.kiosk:
            self.query_one(Instruction).show_instruction(
                instruction(state, self.link_text if self.link else "connected", self._done_take_id()))
            return
        self.query_one(StatusPanel).show_state(state, self.link_text)
        self.query_one(JointStates).show_state(state, self.query_one(LiveView).glyphs)
        self.sub_title = self._subtitle()

    def _subtitle(self) -> str:
        if self.playback is not None:
            return f"playing {self.playback.name}"
        return self.link_text

    def _done_take_id(self) -> str | None:
        if self.done_take is None:
            return None
        take_id, when = self.done_take
        if self.clock() - when > DONE_SHOWN_S or (
                self.live is not None and self.live.state in ("countdown", "recording")):
            return None
        return take_id

    @_while_shown
    def _tick(self) -> None:
        """The frame clock: the played take's next frame; the kiosk's timed messages."""
        if self.playback is not None:
            frame = self.playback.frame(self.clock())
            take = self.playback.take
            self.query_one(LiveView).show_pose(self.playback.positions[frame], take.states[frame],
                                               self.playback.target, self.playback.floor_y)
        if self.kiosk and self.done_take is not None:
            self._show_state()

    # Keys --------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if self.kiosk and action in KIOSK_REFUSED:
            return False
        if action in ("orbit", "zoom", "reset_view"):
            return self.playback is not None
        return True

    def action_record(self) -> None:
        state = None if self.live is None else self.live.state
        cmd = {"countdown": "cancel", "recording": "stop"}.get(state, "record")
        self.send(cmd)

    def action_auto(self) -> None:
        self.send("auto", {"on": not (self.live is not None and self.live.auto)})

    def action_toggle_style(self) -> None:
        view = self.query_one(LiveView)
        view.style_name = SPHERES if view.style_name == SKELETON else SKELETON

    def action_orbit(self, yaw: int, pitch: int) -> None:
        view = self.query_one(LiveView)
        view.orbit = view.orbit.turned(yaw * ORBIT_STEP_DEG, pitch * ORBIT_STEP_DEG)

    def action_zoom(self, direction: int) -> None:
        view = self.query_one(LiveView)
        view.orbit = view.orbit.zoomed(ZOOM_STEP ** direction)

    def action_reset_view(self) -> None:
        if self.playback is not None:
            self.query_one(LiveView).orbit = Orbit(distance_m=_sensor_distance(self.playback))

    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen())

    def selected_takes(self) -> list:
        if self.kiosk:
            return []
        table = self.query_one(TakeList)
        return [table.takes[i] for i in table.selected()]

    def action_play(self) -> None:
        if self.playback is not None:
            self.stop_playback()
            return
        takes = self.selected_takes()
        if not takes:
            self.report("play: no take selected (choose one in the list)")
            return
        self.load_playback(takes[:1], join=False)

    def action_interpolate(self) -> None:
        # Joined in the order they were recorded, whatever order the list shows them in.
        takes = sorted(self.selected_takes(), key=lambda take: (take.date, take.id))
        if len(takes) < 2:
            self.report("interpolate: mark two or more takes with space first")
            return
        self.load_playback(takes, join=True)
        self.queue_jobs("interpolate", takes)

    def action_convert(self) -> None:
        takes = self.selected_takes()
        if not takes:
            self.report("convert: no take selected")
            return
        self.queue_jobs("convert", takes)

    def action_delete(self) -> None:
        takes = self.selected_takes()
        if not takes:
            self.report("delete: no take selected")
            return
        names = ", ".join(t.id for t in takes)

        def answered(yes: bool | None) -> None:
            if yes:
                for take in takes:
                    self.send("delete", {"id": take.id})

        self.push_screen(ConfirmScreen(f"Delete {names}? The take files are removed for good."),
                         answered)

    # Workers -----------------------------------------------------------------------------
    def send(self, cmd: str, args: dict | None = None) -> None:
        if self.link is None:
            self.report(f"{cmd}: not connected to a capture service")
            return
        self.run_worker(lambda: self.link.command(cmd, args), thread=True, group="commands")

    def refresh_takes(self, count_workers: bool = False) -> None:
        if self.link is not None and self.link.connected and not self.kiosk:
            self.run_worker(lambda: self.link.command("takes"), thread=True, group="takes",
                            exclusive=True)
            if count_workers or self.clock() - self.workers_counted_at >= WORKERS_EVERY_S:
                self.workers_counted_at = self.clock()
                self.count_workers()

    @work(thread=True, group="jobs")
    def queue_jobs(self, kind: str, takes: list) -> None:
        try:
            queued = actions.queue_jobs(self.config, self.spool, kind, takes)
        except actions.CannotQueue as exc:
            self.call_from_thread(self.report, str(exc))
            return
        said = "; ".join(f"{job} {'queued' if state == 'queued' else state + ' already'}"
                         for job, state in queued)
        self.call_from_thread(self.notify, f"{kind}: {said}")
        self.call_from_thread(self.refresh_takes, True)

    @work(thread=True, exclusive=True, group="workers")
    def count_workers(self) -> None:
        """Whether anyone will run the queued jobs: the take list says so when nobody will."""
        running = actions.workers_running(self.config, self.spool)
        self.call_from_thread(self._show_workers, running)

    @_while_shown
    def _show_workers(self, running: int | None) -> None:
        self.query_one(TakeList).show_workers(running)

    @work(thread=True, exclusive=True, group="playback")
    def load_playback(self, takes: list, join: bool) -> None:
        try:
            name, take = actions.load_for_playback(self.spool, takes, join)
        except actions.CannotPlay as exc:
            self.call_from_thread(self.report, str(exc))
            return
        self.call_from_thread(self.start_playback, name, take)

    @_while_shown
    def start_playback(self, name: str, take) -> None:
        self.playback = Playback.of(name, take, self.clock())
        self.query_one(LiveView).orbit = Orbit(distance_m=_sensor_distance(self.playback))
        self._tick()
        self._show_state()

    def stop_playback(self) -> None:
        self.playback = None
        self.query_one(LiveView).show_live(self.live)
        self._show_state()


def _sensor_distance(playback: Playback) -> float:
    """Start the orbit where the sensor stood: at the take's own distance from it."""
    z = float(playback.target[2])
    return z if math.isfinite(z) and z > Orbit.MIN_DISTANCE else Orbit().distance_m
