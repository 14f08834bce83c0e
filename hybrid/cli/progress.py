"""Progress on long commands: a tqdm bar on a terminal, a plain line every few seconds into a pipe
or a file (a CI log, ``2> log``), nothing with ``--json``. Every command that trains or searches
for long draws it the same way (:func:`progress_display`)."""

from __future__ import annotations

import re
import sys
import time
from contextlib import nullcontext, redirect_stderr


class ProgressLines:
    """Stands in for stderr while a tqdm bar draws on a pipe or a file: the bar's latest state as
    one plain line every ``every`` seconds and when it closes (the drawn bar left out); any other
    text passes through."""

    encoding = "utf-8"

    def __init__(self, stream, every: float = 5.0):
        self.stream, self.every = stream, every
        self.latest: str | None = None  # the bar's state, not shown yet
        self.shown: str | None = None
        self.shown_at = float("-inf")
        self.drawing = False  # the last text written was the bar's

    def write(self, text: str) -> int:
        if not text:
            return 0
        if text.startswith("\r"):  # tqdm redraws its status line
            self.latest = re.sub(r"\|[^|]*\| ?", " ", text[1:]).rstrip() or None
            self.drawing = True
            if time.monotonic() - self.shown_at >= self.every:
                self._show()
        elif text == "\n" and self.drawing:  # the bar closes: its last state
            self._show()
            self.drawing = False
        else:
            self.stream.write(text)
            self.drawing = False
        return len(text)

    def _show(self) -> None:
        if self.latest and self.latest != self.shown:
            self.stream.write(self.latest + "\n")
            self.stream.flush()
            self.shown = self.latest
        self.shown_at = time.monotonic()

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return False


def progress_display(json_output: bool):
    """(whether to draw progress, the stderr to draw it on): a tqdm bar on a terminal, a line every
    few seconds into a pipe or a file; nothing with --json."""
    if json_output:
        return False, nullcontext()
    if sys.stderr.isatty():
        return True, nullcontext()
    return True, redirect_stderr(ProgressLines(sys.stderr))
