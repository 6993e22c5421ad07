"""The app in a real terminal: tmux, at 80x24 and 160x50, keys sent and the screen read back
with capture-pane, as a person would read it; also as a Linux console (TERM=linux) and with
no colour at all (NO_COLOR)."""

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kiosk_mocap.capture.client import CaptureClient
from kiosk_mocap.tui import digits

ROOT = Path(__file__).resolve().parents[2]
HAVE_TMUX = shutil.which("tmux") is not None
if not HAVE_TMUX and os.environ.get("KIOSK_MOCAP_REQUIRE_TMUX"):
    raise RuntimeError("tmux is required here (KIOSK_MOCAP_REQUIRE_TMUX is set) but not installed")
pytestmark = pytest.mark.skipif(not HAVE_TMUX, reason="needs tmux (apt-get install tmux)")


class Tmux:
    """One app in a tmux server of its own (`-L`), killed at the end."""

    def __init__(self, name: str, cols: int, rows: int, args: list[str], env: dict[str, str]):
        self.server = f"kiosk-mocap-test-{os.getpid()}-{name}"
        # COLUMNS and LINES would override the pane's size (pytest's terminal writer sets them).
        command = ["env", "-u", "COLUMNS", "-u", "LINES", *[f"{k}={v}" for k, v in env.items()],
                   sys.executable, "-m", "kiosk_mocap.cli", "tui", *args]
        self._tmux("new-session", "-d", "-s", "app", "-x", str(cols), "-y", str(rows),
                   shlex.join(command))
        self._tmux("set-option", "-t", "app", "remain-on-exit", "on")
        self.cols, self.rows = cols, rows
        self.pid = int(self._tmux("display-message", "-p", "-t", "app", "#{pane_pid}"))

    def _tmux(self, *args: str) -> str:
        return subprocess.run(["tmux", "-L", self.server, "-f", "/dev/null", *args], cwd=ROOT,
                              capture_output=True, text=True, check=True, timeout=20).stdout

    def screen(self, escapes: bool = False) -> list[str]:
        text = self._tmux("capture-pane", "-p", *(["-e"] if escapes else []), "-t", "app")
        lines = text.split("\n")[:self.rows]
        return lines if escapes else [line.ljust(self.cols) for line in lines]

    def keys(self, *keys: str) -> None:
        self._tmux("send-keys", "-t", "app", *keys)

    def resize(self, cols: int, rows: int) -> None:
        self._tmux("resize-window", "-t", "app", "-x", str(cols), "-y", str(rows))
        self.cols, self.rows = cols, rows

    def dead(self) -> bool:
        return self._tmux("display-message", "-p", "-t", "app", "#{pane_dead}").strip() == "1"

    def wait_for(self, predicate, timeout_s: float = 30.0, what: str = "it",
                 escapes: bool = False) -> list[str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            screen = self.screen(escapes)
            if predicate(screen):
                return screen
            if self.dead():
                break
            time.sleep(0.1)
        raise AssertionError(f"no {what} within {timeout_s:g} s; the screen:\n" + "\n".join(self.screen()))

    def hang_up(self, timeout_s: float = 15.0) -> bool:
        """Close the terminal under the app, as a dropped SSH link does; whether the app
        ended by itself (it is killed if not, so no test leaves one behind)."""
        subprocess.run(["tmux", "-L", self.server, "kill-server"], capture_output=True)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                os.kill(self.pid, 0)
            except ProcessLookupError:
                return True
            time.sleep(0.1)
        os.kill(self.pid, signal.SIGKILL)
        return False

    def close(self) -> None:
        self.hang_up()


@pytest.fixture
def terminal():
    opened = []

    def open_(*args, **kwargs):
        opened.append(Tmux(*args, **kwargs))
        return opened[-1]
    yield open_
    for t in opened:
        t.close()


# SGR colour codes with a hue (30/40 black, 37/47 white, 90-97 greys are not), and the
# introducers of 256 and 24-bit colours.
HUES = set(range(31, 37)) | set(range(41, 47)) | set(range(91, 97)) | set(range(101, 107)) | {38, 48}


def shows(screen: list[str], text: str) -> bool:
    return any(text in line for line in screen)


def big_digit_at(screen: list[str], digit: str) -> bool:
    """The countdown's big `digit`, at any scale, somewhere on the screen."""
    for scale in range(1, 7):
        glyph = digits.lines(digit, scale)
        width = len(glyph[0])
        for r in range(len(screen) - len(glyph) + 1):
            start = 0
            while (c := screen[r].find(glyph[0], start)) >= 0:
                if all(screen[r + k][c:c + width] == glyph[k] for k in range(len(glyph))):
                    return True
                start = c + 1
    return False


INSTRUCTIONS = ("Step onto the mark", "Hold still", "Get ready", "Recording", "Saving", "Done: your take")


def app_args(service) -> list[str]:
    return ["--attach", "--socket", str(service.socket), "--spool", str(service.spool),
            "--config", str(service.config_path)]


def test_at_80x24_the_silhouette_the_countdown_and_the_take_are_on_screen(service, terminal):
    tty = terminal("small", 80, 24, app_args(service), {"TERM": "xterm-256color"})
    tty.wait_for(lambda s: shows(s, "state   ready"), 60, "a tracked person")
    # The silhouette: a filled body of blocks in the live view, in the person's colour
    # (#3a8fd8, 68 of the 256).
    tty.wait_for(lambda s: sum(line[:56].count("█") for line in s[2:14]) > 10, 30,
                 "the silhouette's blocks")
    tty.wait_for(lambda s: any("38;5;68m█" in line for line in s[2:14]), 30, "the silhouette",
                 escapes=True)
    # The countdown counts down in big digits: 2, 1, then the recording. The visitor stands
    # still for 3 s of the scene's loop; one who is still walking in may be lost when the
    # countdown ends (the service then does not record), so try again at the next visit.
    for attempt in range(3):
        tty.wait_for(lambda s: shows(s, "state   ready"), 30, "a tracked person")
        with CaptureClient(service.socket) as client:
            client.record(countdown_s=2.0, duration_s=1.0)
        try:
            for digit in "21":
                tty.wait_for(lambda s: big_digit_at(s, digit), 10, f"a big {digit}")
            screen = tty.wait_for(lambda s: shows(s, "state   recording"), 5, "the recording")
            break
        except AssertionError:
            if attempt == 2:
                raise
            tty.wait_for(lambda s: shows(s, "state   waiting"), 30, "the visitor gone")
    take_id = next(line.split("take    ")[1].split()[0] for line in screen if "take    T" in line)
    tty.wait_for(lambda s: any(take_id in line and "finished" in line for line in s), 30,
                 f"{take_id} finished in the take list")


def test_a_linux_console_without_colour_still_shows_the_person_and_the_help(service, terminal):
    tty = terminal("console", 160, 50, app_args(service), {"TERM": "linux", "NO_COLOR": "1"})
    # No colour to paint it with: the silhouette is drawn in block characters, the joints in
    # the console font's plain O o x, the borders single lines.
    def person_drawn(screen):
        live = [line[:125] for line in screen[2:34]]
        return (sum(line.count(ch) for line in live for ch in "█▀▄░▒") > 30
                and any(ch in line[1:124] for line in live for ch in "Oox"))
    tty.wait_for(lambda s: shows(s, "state   ready") and person_drawn(s), 60, "the person drawn")
    # Not one hue on the screen: only black, white and greys (Textual's NO_COLOR filter).
    codes = [int(c) for seq in re.findall(r"\x1b\[([\d;]*)m", "".join(tty.screen(escapes=True)))
             for c in seq.split(";") if c]
    assert not set(codes) & HUES, sorted(set(codes) & HUES)
    tty.keys("?")
    tty.wait_for(lambda s: shows(s, "Keys") and shows(s, "record with a countdown"), 10, "the help")
    tty.keys("Escape")
    tty.wait_for(lambda s: not shows(s, "record with a countdown"), 10, "the help closed")
    tty.keys("q")
    deadline = time.monotonic() + 15
    while not tty.dead() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert tty.dead()


def test_the_kiosk_on_a_console_survives_a_resize_and_has_no_quit(service, terminal):
    tty = terminal("kiosk", 80, 24, [*app_args(service), "--kiosk"], {"TERM": "linux"})
    tty.wait_for(lambda s: any(shows(s, words) for words in INSTRUCTIONS), 60, "the instruction")
    tty.keys("q")
    tty.keys("C-c")
    tty.resize(100, 30)

    def centred_instruction(screen):
        for line in screen:
            if any(words in line for words in INSTRUCTIONS):
                left, right = len(line) - len(line.lstrip()), 100 - len(line.rstrip())
                return abs(left - right) <= 2
        return False
    # Laid out again for the new width: the instruction centred across 100 columns.
    tty.wait_for(centred_instruction, 20, "the instruction centred after the resize")
    assert not tty.dead()
    # The terminal goes away (an SSH link drops): the app ends by itself, nothing left running.
    assert tty.hang_up(), "the app outlived its terminal"
