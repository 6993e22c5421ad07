"""The take list: every take with its date, length, frames, tracked share and jobs; one or
several selected (space marks, the cursor row counts when nothing is marked)."""

from __future__ import annotations

from rich.text import Text
from textual.binding import Binding
from textual.coordinate import Coordinate
from textual.widgets import DataTable
from textual.widgets.data_table import CellDoesNotExist

from ..model import TakeRow

# key, label, width (None: as wide as the cells; fixed ones keep the list steady as it fills)
COLUMNS = (("mark", " ", 1), ("id", "take", 6), ("date", "date", 10), ("length", "length", 7),
           ("frames", "frames", 6), ("tracked", "tracked", 7), ("status", "status", 9),
           ("jobs", "jobs", None))
JOB_STYLES = {"done": "green", "running": "bold yellow", "queued": "cyan", "failed": "bold red"}


def jobs_text(jobs: dict[str, str]) -> Text:
    if not jobs:
        return Text("-", "dim")
    text = Text()
    for i, (kind, state) in enumerate(sorted(jobs.items())):
        if i:
            text.append(" ")
        text.append(f"{kind}:{state}", JOB_STYLES.get(state, ""))
    return text


def workers_note(running: int | None, takes) -> str:
    """Under the list: who runs the jobs, and a warning when queued jobs have nobody to."""
    waiting = sum(state == "queued" for take in takes for state in take.jobs.values())
    if running is None:
        return ""
    if running == 0:
        if waiting:
            return (f"no job worker is running: {waiting} queued job{'s' * (waiting != 1)} "
                    "wait (start one: kiosk-mocap worker)")
        return "no job worker is running"
    return f"{running} job worker{'s' * (running != 1)} running"


def row_cells(take: TakeRow, marked: bool) -> tuple:
    tracked = "-" if take.tracked_share is None else f"{take.tracked_share * 100:.0f}%"
    status = Text(take.status, "bold magenta" if take.status in ("recovered", "cut") else "")
    return ("*" if marked else " ", take.id, take.date, f"{take.duration_s:.1f} s",
            str(take.frames), tracked, status, jobs_text(take.jobs))


class TakeList(DataTable):
    """Rows keyed by take id, updated in place so the cursor stays on its take."""

    BINDINGS = [Binding("space", "toggle_mark", "Mark", show=True)]

    def __init__(self, *args, **kwargs):
        super().__init__(*args, cursor_type="row", zebra_stripes=False, **kwargs)
        self.takes: dict[str, TakeRow] = {}
        self.marked: set[str] = set()
        self.job_workers: int | None = None     # running; None: the queue cannot tell

    def on_mount(self) -> None:
        for key, label, width in COLUMNS:
            self.add_column(label, key=key, width=width)

    def show_takes(self, takes: list[TakeRow]) -> None:
        wanted = [t.id for t in takes]
        for gone in [i for i in self.takes if i not in set(wanted)]:
            self.remove_row(gone)
            self.takes.pop(gone)
            self.marked.discard(gone)
        current = self.cursor_take()
        added = False
        for take in takes:
            cells = row_cells(take, take.id in self.marked)
            if take.id not in self.takes:
                self.add_row(*cells, key=take.id)
                added = True
            elif take != self.takes[take.id]:
                for (key, _, _), value in zip(COLUMNS, cells):
                    self.update_cell(take.id, key, value, update_width=key == "jobs")
            self.takes[take.id] = take
        self.takes = {take_id: self.takes[take_id] for take_id in wanted}
        if added:
            self.sort("date", "id", reverse=True)    # the order of model.parse_takes
        if current in self.takes:
            self.move_cursor(row=self.get_row_index(current))
        self.border_subtitle = workers_note(self.job_workers, self.takes.values())

    def show_workers(self, running: int | None) -> None:
        self.job_workers = running
        self.border_subtitle = workers_note(running, self.takes.values())

    def cursor_take(self) -> str | None:
        if not self.takes or self.cursor_row < 0 or self.row_count == 0:
            return None
        try:
            return self.coordinate_to_cell_key(Coordinate(self.cursor_row, 0)).row_key.value
        except CellDoesNotExist:
            return None

    def selected(self) -> list[str]:
        """The marked takes in list order, or the one under the cursor."""
        if self.marked:
            return [i for i in self.takes if i in self.marked]
        current = self.cursor_take()
        return [] if current is None else [current]

    def action_toggle_mark(self) -> None:
        current = self.cursor_take()
        if current is None:
            return
        self.marked ^= {current}
        self.update_cell(current, "mark", "*" if current in self.marked else " ")
