"""The method checks of `methods.checks` as the suite's tests use them: the same functions, with a
check that does not apply to a method (`methods.checks.CheckSkipped`) turned into a pytest skip."""
from __future__ import annotations

import functools

import pytest

from methods import checks as _checks
from methods.checks import (  # noqa: F401 - the helpers the tests use, under their old names
    accepted_options,
    fitted_method,
    permuted,
    range_normalised,
    relative_gap,
    tiny_train_set,
    transformed,
)


def _skipping(check):
    @functools.wraps(check)
    def run(*args, **kwargs):
        try:
            return check(*args, **kwargs)
        except _checks.CheckSkipped as skipped:
            pytest.skip(str(skipped))

    return run


check_config_covers_parameters = _skipping(_checks.check_config_covers_parameters)
check_rebuilt_from_config_predicts_the_same = _skipping(_checks.check_rebuilt_from_config_predicts_the_same)
check_well_formed = _skipping(_checks.check_well_formed)
check_input_not_mutated = _skipping(_checks.check_input_not_mutated)
check_no_state_across_calls = _skipping(_checks.check_no_state_across_calls)
check_pickle_round_trip = _skipping(_checks.check_pickle_round_trip)
check_vertex_permutation_equivariance = _skipping(_checks.check_vertex_permutation_equivariance)
check_declared_order_dependence = _skipping(_checks.check_declared_order_dependence)
check_declared_invariances = _skipping(_checks.check_declared_invariances)
