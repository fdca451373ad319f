"""Help that teaches, generated over every subcommand: each option has a help line, and each
option with a default value shows it."""
from __future__ import annotations

import argparse

import pytest

from bench.cli import make_parser


def _options(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ("bench",)):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, (*prefix, name))
        elif not isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            yield prefix, parser, action


OPTIONS = list(_options(make_parser()))
IDS = [" ".join(p) + " " + (a.option_strings[-1] if a.option_strings else a.dest) for p, _, a in OPTIONS]


def test_every_subcommand_is_covered():
    covered = {p[1] for p, _, _ in OPTIONS if len(p) > 1}
    assert covered >= {"run", "train", "report", "predict", "evaluate", "datasets", "profile"}


@pytest.mark.parametrize("where, parser, action", OPTIONS, ids=IDS)
def test_every_option_has_help_that_shows_its_default(where, parser, action):
    assert action.help, f"{' '.join(where)} {action.option_strings or action.dest}: no help line"
    formatter = parser._get_formatter()
    text = formatter._expand_help(action) if hasattr(formatter, "_expand_help") else action.help
    if action.option_strings and action.default not in (None, False, argparse.SUPPRESS):
        assert "default" in text, f"{' '.join(where)} {action.option_strings}: help does not show its default"
