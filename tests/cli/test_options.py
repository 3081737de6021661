from __future__ import annotations

import argparse

import pytest

from cableroute.cli import options
from cableroute.execution.config import ExecutionConfig


def _parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    options.add_episode_options(p)
    return p.parse_args(argv)


def test_shared_options_default_to_the_execution_config_defaults():
    config = options.execution_config(_parse([]))
    default = ExecutionConfig()
    assert config.closed_loop
    assert config.retry_budget == default.retry_budget
    assert config.stretch_standoff == default.stretch_standoff
    assert config.confirm_route == default.confirm_route
    assert config.retry_fallback == default.retry_fallback == ""


def test_retry_fallback_reaches_the_config_and_a_bad_name_is_refused():
    from cableroute.core.errors import CableRouteError

    assert options.execution_config(_parse(["--retry-fallback", "rule"])).retry_fallback == "rule"
    with pytest.raises(CableRouteError, match="unknown policy"):
        options.execution_config(_parse(["--retry-fallback", "nosuch"]))


def test_no_confirm_route_turns_the_check_off():
    assert not options.execution_config(_parse(["--no-confirm-route"])).confirm_route


def test_retry_budget_and_standoff_reach_the_execution_config():
    config = options.execution_config(
        _parse(["--retry-budget", "0", "--stretch-standoff", "0", "--loop", "open"])
    )
    assert config.retry_budget == 0 and config.stretch_standoff == 0.0 and not config.closed_loop


def test_place_shift_reaches_the_arms_motion_limits():
    from cableroute.sim.task import motion_limits

    config = options.execution_config(_parse(["--place-shift", "0.03"]))
    assert config.place_shift == 0.03 and motion_limits(config).place_shift == 0.03
    assert ExecutionConfig.from_dict({"closed_loop": True}).place_shift == 0.0
    with pytest.raises(SystemExit):
        _parse(["--place-shift", "0.5"])
    axis = options.execution_config(_parse(["--place-shift", "0.03", "--place-shift-mode", "axis"]))
    assert motion_limits(axis).place_shift_mode == "axis"
    assert ExecutionConfig.from_dict({"closed_loop": True}).place_shift_mode == "ring"
    with pytest.raises(SystemExit):
        _parse(["--place-shift-mode", "spiral"])


@pytest.mark.parametrize("bad", ["-1", "2.5", "x", "51"])
def test_a_bad_retry_budget_is_a_usage_error(bad, capsys):
    with pytest.raises(SystemExit) as exit_info:
        _parse(["--retry-budget", bad])
    assert exit_info.value.code == 2
    assert "--retry-budget" in capsys.readouterr().err


def test_min_confidence_reaches_the_config_and_is_checked():
    assert options.execution_config(_parse(["--min-confidence", "0"])).min_confidence == 0.0
    assert options.execution_config(_parse([])).min_confidence == ExecutionConfig.min_confidence
    with pytest.raises(SystemExit):
        _parse(["--min-confidence", "2"])
