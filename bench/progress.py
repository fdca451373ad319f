"""Progress bars for long loops (tqdm on stderr; silent when not a terminal unless asked)."""
from __future__ import annotations

import os
import sys

from tqdm.auto import tqdm


def progress(iterable, *, desc: str = "", total: int | None = None, **kwargs):
    """Wrap an iterable in a progress bar shown on stderr.

    Shown on a terminal, hidden otherwise (CI logs), unless SCHELLING_PROGRESS=1 forces it.
    """
    forced = os.environ.get("SCHELLING_PROGRESS")
    disable = (forced == "0") or (forced != "1" and not sys.stderr.isatty())
    return tqdm(iterable, desc=desc, total=total, disable=disable, leave=False, dynamic_ncols=True, **kwargs)
