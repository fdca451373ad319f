"""The one validation layer of command-line values: argparse types that reject a bad value with
a one-line message naming the option (exit 2, nothing written), and a parser whose errors are
one line (argparse's own print the whole usage first)."""
from __future__ import annotations

import argparse
import math


class DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows every option's default: "(default: X)" is added to a help line that does
    not already say its default, for options whose default is a value (not None or a flag off)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (not action.option_strings or default in (None, False, argparse.SUPPRESS) or "default" in text
                or isinstance(action, argparse._VersionAction)):
            return text
        shown = ",".join(str(v) for v in default) if isinstance(default, (tuple, list)) else "%(default)s"
        return f"{text} (default: {shown})" if text else f"(default: {shown})"


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line: ``bench run: error: argument --tolerance: ...``,
    and whose help shows every default (`DefaultsFormatter`)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(text: str, kind) -> float:
    try:
        value = kind(text)
    except ValueError:
        expected = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def number_in(low: float | None = None, high: float | None = None, *, kind=float, low_open: bool = True):
    """An argparse type: a finite number (or integer) in (low, high] (low_open) or [low, high]."""
    def parse(text: str):
        value = _number(text.strip(), kind)
        below = low is not None and (value <= low if low_open else value < low)
        if below or (high is not None and value > high):
            if kind is int and high is None:
                assert low is not None  # with no upper bound only the lower one can be missed
                want = f"an integer >= {low + 1 if low_open else low}"
            elif high is None:
                want = f"a number {'>' if low_open else '>='} {low:g}"
            else:
                want = f"a number in {'(' if low_open else '['}{low:g}, {high:g}]"
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return value
    return parse


def list_of(item_type):
    """An argparse type: a non-empty comma-separated list of item_type values, as a tuple."""
    def parse(text: str):
        items = [part for part in text.split(",") if part.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
        return tuple(item_type(part) for part in items)
    return parse


def poor_mesh_list(text: str) -> tuple[str, ...]:
    """An argparse type: comma-separated names of `shapes.poor_meshes.POOR_MESHES`, or 'none'."""
    from shapes.poor_meshes import POOR_MESHES

    if text.strip() == "none":
        return ()
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    unknown = [n for n in names if n not in POOR_MESHES]
    if not names or unknown:
        raise argparse.ArgumentTypeError(f"expected 'none' or names from {', '.join(POOR_MESHES)}, got {text!r}")
    return names


def perturbation_list(text: str):
    """An argparse type: `shapes.perturb.parse_perturbations` ('all', kinds, kind@level)."""
    from shapes.perturb import PerturbationError, parse_perturbations

    try:
        return parse_perturbations(text)
    except PerturbationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


positive = number_in(0.0)
positive_int = number_in(0, kind=int)
nonnegative_int = number_in(0, kind=int, low_open=False)
percent = number_in(0.0, 100.0)
nonnegative = number_in(0.0, low_open=False)
seed_list = list_of(nonnegative_int)
positive_list = list_of(positive)
percent_list = list_of(percent)


def tolerance_override(text: str) -> tuple[str, float]:
    """An argparse type: PATTERN=TOLERANCE, an fnmatch pattern of golden entries and its tolerance."""
    try:
        pattern, value = text.rsplit("=", 1)
        return pattern, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected PATTERN=TOLERANCE, got {text!r}") from None


def face_count(text: str) -> int:
    """An argparse type: a whole number of faces, at least 100."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 100:
        raise argparse.ArgumentTypeError(f"expected a whole number of faces of at least 100, got {text!r}")
    return value


class UsageError(ValueError):
    """A command-line value that parses but cannot be used; `bench.cli.main` prints it as
    ``bench: error: MESSAGE`` and exits 2, as for any bad input."""
