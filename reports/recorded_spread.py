"""The spread over training seeds, recorded once per (dataset, profile), for tables of runs that
train one seed per learned unit.

A one-seed run's CIs resample test meshes only: they say how much the mean would move on other
meshes, not how much it moves with another training seed or another CPU's float kernels (the
same one-seed command gave schellingformer-bce minus dgcnn +0.033 [+0.008, +0.055] with seeds 0-2
here and −0.031 [−0.064, +0.002] from a fresh clone on an AVX-512 CPU). Such a run's Table 1 and
paired table therefore state that it has one seed and show the sd over seeds measured for its
dataset and profile, where one was recorded here (docs/calibration.md, "What the shared protocol
measures": `bench run --methods all`, quick, seeds 0, 1, 2, 64 test meshes).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RecordedSpread:
    source: str
    f1_sd: dict[str, float]  # {method: sd (ddof=1) over seeds of the mean test F1}


RECORDED: dict[tuple[str, str], RecordedSpread] = {
    ("synthetic-v2", "quick"): RecordedSpread(
        source="docs/calibration.md: bench run --methods all, quick, seeds 0-2, 64 test meshes, at the built-in "
               "options (AdamW lr 3e-3)",
        f1_sd={"schellingformer": 0.005, "schellingformer-bce": 0.025, "pointnet2": 0.002, "dgcnn": 0.013,
               "pointnet2-sphm": 0.013, "dgcnn-sphm": 0.004}),
}


def recorded_spread(dataset: str, profile: str) -> RecordedSpread | None:
    """The recorded seed spread of (dataset, profile), or None."""
    return RECORDED.get((dataset, profile))


def one_seed_note(dataset: str, profile: str, learned: list[str]) -> str:
    """What a table of a run with one seed per learned unit says about the seed spread."""
    text = ("One training seed per learned unit: the CIs are over test meshes only and leave out the spread over "
            "training seeds (and over CPUs' float kernels).")
    spread = recorded_spread(dataset, profile)
    known = [m for m in learned if spread and m in spread.f1_sd]
    if not spread or not known:
        return text + f" No seed spread is recorded for {dataset} at profile {profile}: train --seed 0,1,2 to see it."
    values = ", ".join(f"{m} {spread.f1_sd[m]:.3f}" for m in known)
    return (f"{text} Recorded sd over seeds of mean test F1 on {dataset} at {profile} ({spread.source}): {values}; "
            "a difference within about twice these is not resolved by one seed.")
