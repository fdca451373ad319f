"""Every hand-made mutant of `tests/mutants.py` is killed by the tests it names, and those tests
pass on the unmutated tree (so a kill means the bug, not a broken test)."""
from __future__ import annotations

import pytest

from tests.mutants import MUTANTS, Mutant, run_mutant

pytestmark = pytest.mark.slow  # a copy of the tree and a pytest run per mutant: make test-fast leaves them out


def test_the_named_tests_pass_without_a_mutant():
    killers = tuple(dict.fromkeys(k for m in MUTANTS for k in m.killers))
    killed, output = run_mutant(Mutant("pyproject.toml", "[project]", "[project]", "no change", killers))
    assert not killed, output


@pytest.mark.parametrize("mutant", MUTANTS, ids=[f"{m.path}: {m.bug}" for m in MUTANTS])
def test_mutant_is_killed(mutant):
    killed, output = run_mutant(mutant)
    assert killed, f"SURVIVED {mutant.path}: {mutant.bug}; {', '.join(mutant.killers)} still pass\n{output}"
