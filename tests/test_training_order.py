"""The order in which a run starts its trainings (`bench.runner.longest_first`)."""
from __future__ import annotations

from bench.runner import STEP_SECONDS, longest_first
from methods.registry import get_spec, method_names


def learned_methods() -> list[str]:
    return [name for name in method_names() if get_spec(name).learned]


def test_costliest_networks_start_first_and_ties_keep_their_order():
    units = [(name, seed) for seed in (0, 1) for name in learned_methods()]
    ordered = longest_first(units)
    assert sorted(ordered) == sorted(units)
    costs = [STEP_SECONDS[get_spec(name).architecture] for name, _ in ordered]
    assert costs == sorted(costs, reverse=True)
    for cost in set(costs):  # within one network cost, the run's own order
        same = [u for u in units if STEP_SECONDS[get_spec(u[0]).architecture] == cost]
        assert [u for u in ordered if u in same] == same


def test_every_learned_architecture_has_a_step_cost():
    assert {get_spec(name).architecture for name in learned_methods()} <= set(STEP_SECONDS)
