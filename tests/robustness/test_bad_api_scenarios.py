"""Bad input to the public scenario API (generators, ``perturb``, ``validate_scenario``,
``save_scenario``, ``scenario_from_dict``): a one-line ``ScenarioError``, never numpy's seed
errors, an ``AttributeError`` or an ``OSError``, and a file on disk left as it was."""

from __future__ import annotations

import dataclasses
import math

import pytest

from cableroute.core.errors import ScenarioError
from cableroute.scenario import (
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
    validate_scenario,
)
from cableroute.scenario.generate import generate_scenario, perturb, trial_scenario
from cableroute.scenario.hard import generate_hard_scenario

NAN = math.nan
DEFAULT = load_scenario("default")


def refused(call, phrase: str) -> None:
    with pytest.raises(ScenarioError, match=phrase) as e:
        call()
    assert "\n" not in str(e.value)


SEEDS = [-1, 1.5, "a", None, True]


@pytest.mark.parametrize("seed", SEEDS, ids=[repr(s) for s in SEEDS])
def test_generators_refuse_seeds_numpy_would_reject_or_randomise(seed):
    """numpy's "expected non-negative integer" / SeedSequence errors; None drew a different
    scenario on every call, all named ``gen-None``."""
    refused(lambda: generate_scenario(seed), "generate_scenario: seed must be a whole number")
    refused(lambda: generate_hard_scenario(seed), "generate_hard_scenario: seed must be")
    refused(lambda: perturb(DEFAULT, seed), "perturb: seed must be a whole number")


def test_trial_scenario_still_takes_none_as_unjittered():
    assert trial_scenario(DEFAULT, None) is DEFAULT


GENERATE = [
    ("n-fraction", {"n_fixtures": 2.5}, "n_fixtures must be >= 1"),
    ("n-text", {"n_fixtures": "3"}, "n_fixtures must be >= 1"),
    ("n-triple", {"n_fixtures": (1, 2, 3)}, "n_fixtures must be >= 1"),
    ("table-one-number", {"table_size": (1.0,)}, "table_size must be two positive numbers"),
    ("table-zero", {"table_size": (0.0, 0.0)}, "table_size must be two positive numbers"),
    ("table-nan", {"table_size": (NAN, 0.8)}, "table_size must be"),
    ("post-negative", {"post_radius": -1.0}, r"post_radius must be in \[0.002, 0.05\]"),
    ("post-nan", {"post_radius": NAN}, "post_radius must be in"),
    ("name-int", {"name": 5}, "name must be a str or None"),
    ("jitter-text", {"jitter": "x"}, "jitter must be a Jitter or None"),
    ("cable-text", {"cable": "rope"}, "cable must be a CableSpec or None"),
]


@pytest.mark.parametrize("case", GENERATE, ids=[c[0] for c in GENERATE])
def test_generate_scenario_refuses_bad_arguments_at_once(case):
    """These reached a bare IndexError/AttributeError, or ran all 2000 attempts to say "try
    fewer fixtures"."""
    refused(lambda: generate_scenario(0, max_attempts=3, **case[1]), case[2])


def test_generate_hard_scenario_refuses_a_bad_table():
    refused(lambda: generate_hard_scenario(0, table_size=(0.0, 0.0)), "table_size must be")


def test_perturb_refuses_a_non_scenario():
    refused(lambda: perturb(None, 0), "perturb: expected a Scenario")  # type: ignore[arg-type]


WRONG_TYPES = [
    ("not-a-scenario", None, "expected a Scenario, got NoneType"),
    ("cable-text", dataclasses.replace(DEFAULT, cable="rope"), "cable: expected a CableSpec"),
    ("name-int", dataclasses.replace(DEFAULT, name=5), "name: expected a str"),
    ("fixture-text", dataclasses.replace(DEFAULT, fixtures=("A",)), r"fixtures\[0\]: expected"),
    ("jitter-none", dataclasses.replace(DEFAULT, jitter=None), "jitter: expected a Jitter"),
]


@pytest.mark.parametrize("case", WRONG_TYPES, ids=[c[0] for c in WRONG_TYPES])
def test_validate_scenario_names_a_field_of_the_wrong_type(case, tmp_path):
    _, scenario, phrase = case
    refused(lambda: validate_scenario(scenario), phrase)
    refused(lambda: save_scenario(scenario, tmp_path / "x.toml"), phrase)
    assert not (tmp_path / "x.toml").exists()


def test_huge_integer_in_a_scenario_dict_is_named():
    """``10**400`` raised OverflowError from math.isfinite."""
    doc = scenario_to_dict(DEFAULT)
    doc["fixtures"][0]["position"] = [10**400, 0]
    refused(lambda: scenario_from_dict(doc), r"fixtures\[0\].position: expected \[x, y\] finite")
    doc = scenario_to_dict(DEFAULT)
    doc["cable"]["length"] = 10**400
    refused(lambda: scenario_from_dict(doc), "cable.length: expected a finite number")


def test_scenario_from_dict_takes_a_non_string_source():
    assert scenario_from_dict(scenario_to_dict(DEFAULT), source=5).source == "5"


def test_save_scenario_refuses_unwritable_paths_keeping_files(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep")
    refused(lambda: save_scenario(DEFAULT, tmp_path), "it is a folder")
    refused(lambda: save_scenario(DEFAULT, blocker / "x.toml"), "cannot write")
    refused(lambda: save_scenario(DEFAULT, tmp_path / "a\0b.toml"), "NUL")
    assert blocker.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_save_scenario_writes_and_replaces(tmp_path):
    path = tmp_path / "sub" / "s.toml"
    save_scenario(DEFAULT, path)
    save_scenario(DEFAULT, path)
    assert load_scenario(path) == DEFAULT
    assert sorted(p.name for p in path.parent.iterdir()) == ["s.toml"]


def test_load_scenario_refuses_a_nul_in_the_path():
    refused(lambda: load_scenario("a\0b.toml"), "NUL")


@pytest.mark.parametrize("value", [None, "default", {}], ids=["none", "text", "dict"])
def test_scenario_to_dict_and_goal_is_feasible_refuse_a_non_scenario(value):
    """Both were an AttributeError ('NoneType' object has no attribute 'cable')."""
    from cableroute.scenario.generate import goal_is_feasible
    from cableroute.scenario.io import scenario_to_dict

    refused(lambda: scenario_to_dict(value), "expected a Scenario")
    refused(lambda: goal_is_feasible(value), "expected a Scenario")
    assert scenario_to_dict(DEFAULT)["name"] == DEFAULT.name
