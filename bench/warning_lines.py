"""Python warnings as one log line each, and each distinct warning once per process.

Python's default rendering adds the warning's source line, so a log under nohup or CI shows
code; and a warning about one mesh raised by every evaluator of that mesh repeats. The CLI
installs ``show_one_line`` instead: ``bench: warning: <message> (<Category>)``.
"""
from __future__ import annotations

import contextlib
import sys
import warnings

_seen: set[tuple[str, str]] = set()


def show_one_line(message, category, filename, lineno, file=None, line=None) -> None:
    """A `warnings.showwarning` replacement: one line, repeats of the same text dropped."""
    text = " ".join(str(message).split())
    key = (category.__name__, text)
    if key in _seen:
        return
    _seen.add(key)
    stream = file if file is not None else sys.stderr
    # a closed or broken stream must not turn a warning into an error
    with contextlib.suppress(OSError, ValueError):
        print(f"bench: warning: {text} ({category.__name__})", file=stream, flush=True)


def install() -> None:
    """Render every later warning of this process (and of the workers it forks) by `show_one_line`."""
    warnings.showwarning = show_one_line
