"""Progress of long phases on stderr: a tqdm bar on a terminal, one status line when the
phase starts and one when it ends otherwise (a log file or a pipe), nothing when disabled."""

from __future__ import annotations

import contextlib
import sys
import time


@contextlib.contextmanager
def progress_bar(total: int, description: str, enabled: bool = True):
    """A tqdm bar of *total* steps, status lines where stderr is not a terminal, or a
    do-nothing stand-in when *enabled* is false."""
    if not enabled:
        yield _Silent()
    elif not sys.stderr.isatty():
        status = _StatusLines(total, description)
        yield status
        status.finish()
    else:
        from tqdm import tqdm

        with tqdm(total=total, desc=description, unit="trial", file=sys.stderr, leave=False,
                  disable=None, dynamic_ncols=True) as bar:
            yield bar


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass


class _StatusLines(_Silent):
    """``description: N trials ...`` at the start and ``description: n of N in S s`` at the end."""

    def __init__(self, total: int, description: str):
        self.total, self.description, self.done, self.note = total, description, 0, ""
        self.started = time.perf_counter()
        print(f"{description}: {total} trials ...", file=sys.stderr, flush=True)

    def update(self, n: int = 1) -> None:
        self.done += n

    def set_postfix_str(self, text: str) -> None:
        self.note = text

    def finish(self) -> None:
        note = f" ({self.note})" if self.note else ""
        print(f"{self.description}: {self.done} of {self.total} in {time.perf_counter() - self.started:.1f} s{note}",
              file=sys.stderr, flush=True)
