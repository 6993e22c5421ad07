"""Errors a user can act on.

Every error that reaches the command line says what went wrong, where (file and line when there
is one) and what to do. InputError means the input was bad (exit code 2); anything else that
escapes is an internal failure (exit code 1).
"""

from __future__ import annotations

import os


class KioskError(Exception):
    """An error with a message meant for the person at the terminal."""

    exit_code = 1

    def __init__(self, message: str, path: str | os.PathLike | None = None,
                 line: int | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        self.hint = hint

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path + (f":{self.line}" if self.line is not None else "") + ": "
        text = where + self.message
        if self.hint:
            text += f"\n  {self.hint}"
        return text


class InputError(KioskError):
    """The input file or the command line was bad."""

    exit_code = 2
