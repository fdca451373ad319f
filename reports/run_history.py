"""What wrote a run folder, and which seeds its rows hold: the provenance a report shows must
describe the rows it shows, also when several commands wrote into one folder.

- ``seeds_shown``: per method, the seeds present in the rows (not the last command's --seeds);
- ``history``: every command recorded in run.json's ``history`` (``bench.store.RunStore.append_history``),
  oldest first. A folder written before the history was kept yields the one command its
  provenance names, marked as such.
"""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from bench.run_record import RunRecord


@dataclass(frozen=True)
class CommandRecord:
    """One command that wrote to the folder."""

    kind: str  # run, evaluate, robustness, rescore, train
    command: str
    utc: str
    commit: str  # short commit, "n/a" when unknown; "+dirty" appended for a dirty tree
    wrote: str  # units computed by it, or what it added
    recorded: bool  # False: reconstructed from a folder's provenance (written before the history)


def seeds_shown(results: pd.DataFrame, methods: list[str]) -> dict[str, list[int]]:
    """{method: sorted seeds of its rows} over `results` (the rows a report renders)."""
    if results.empty:
        return {}
    present = results.groupby("method")["seed"].unique()
    return {m: sorted(int(s) for s in present[m]) for m in methods if m in present.index}


def seeds_text(seeds: dict[str, list[int]]) -> str:
    """"0" when every method has the same seeds; otherwise "random 0, 1; msg 0"."""
    distinct = {tuple(s) for s in seeds.values()}
    if not seeds:
        return "n/a"
    if len(distinct) == 1:
        return ", ".join(str(s) for s in next(iter(distinct)))
    return "; ".join(f"{m} {', '.join(str(s) for s in v)}" for m, v in seeds.items())


def _short(commit: str | None, dirty) -> str:
    if not commit:
        return "n/a"
    return commit[:10] + ("+dirty" if dirty else "")


def history(record: RunRecord) -> list[CommandRecord]:
    """The commands that wrote the folder, oldest first (module docstring)."""
    entries = record.history
    if entries:
        out = []
        for e in entries:
            wrote = e.get("units_computed")
            wrote_text = ", ".join(wrote) if wrote else ("nothing new" if wrote is not None else "n/a")
            out.append(CommandRecord(kind=str(e.get("kind", "n/a")), command=str(e.get("command", "n/a")),
                                     utc=str(e.get("utc", "n/a")),
                                     commit=_short(e.get("git_commit"), e.get("git_dirty")), wrote=wrote_text,
                                     recorded=True))
        return out
    prov = record.provenance
    git = prov.get("git", {})
    return [CommandRecord(kind="run", command=str(prov.get("command") or "n/a"),
                          utc=str(prov.get("started_utc") or "n/a"), commit=_short(git.get("commit"), git.get("dirty")),
                          wrote=", ".join(record.unit_order) or "n/a", recorded=False)]
