"""Bad options and actions of the Gym environment: one-line ``CableRouteError`` before any
simulation step, the episode's state (step count, held cable) left as it was."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cableroute.core.errors import CableRouteError, PrimitiveError

OPTIONS = [
    ("perception", {"perception": "xray"}, "perception must be one of"),
    ("width-0", {"width": 0}, "width must be a whole number >= 16"),
    ("height-float", {"height": 48.5}, "height must be a whole number"),
    ("width-huge", {"width": 100_000}, "at most 4096 px"),
    ("max-steps-0", {"max_steps": 0}, "max_steps must be a whole number >= 1"),
    ("render-human", {"render_mode": "human"}, "render_mode must be one of"),
]


@pytest.mark.parametrize("case", OPTIONS, ids=[c[0] for c in OPTIONS])
def test_bad_env_options_refused(case):
    from cableroute.envs.routing import CableRoutingEnv

    _, kwargs, phrase = case
    with pytest.raises(CableRouteError, match=phrase) as info:
        CableRoutingEnv("default", **kwargs)
    assert "\n" not in str(info.value)


GOOD = {"kind": 1, "pick": (0.0, 0.0), "place": (0.0, 0.1), "use_holder": 1, "holder": (-0.3, 0)}


def _with(**change: object) -> dict:
    action = dict(GOOD)
    for key, value in change.items():
        if value is None:
            action.pop(key)
        else:
            action[key] = value
    return action


ACTIONS = [
    ("not-a-dict", [1, 2], "an action is a dict"),
    ("kind-5", _with(kind=5), "action['kind']: expected 0 stretch"),
    ("kind-bool", _with(kind=True), "action['kind']"),
    ("kind-text", _with(kind="jump"), "action['kind']"),
    ("kind-missing", _with(kind=None), "action['kind']"),
    ("place-missing", _with(place=None), "action has no 'place'"),
    ("pick-3d", _with(pick=(0, 0, 0)), "action['pick']: expected (x, y)"),
    ("pick-text", _with(pick="here"), "action['pick']: expected (x, y) numbers"),
    ("place-nan", _with(place=(math.nan, 0.0)), "action['place']: expected finite numbers"),
    ("holder-inf", _with(holder=(math.inf, 0.0)), "action['holder']: expected finite"),
    ("use-holder-2", _with(use_holder=2), "action['use_holder']: expected 0 or 1"),
    ("kind-fraction", _with(kind=1.5), "action['kind']: expected 0 stretch"),
    ("use-holder-fraction", _with(use_holder=0.5), "action['use_holder']: expected 0 or 1"),
    ("pick-off-table", _with(pick=(100.0, 100.0)), "action['pick']: (100.000, 100.000) lies off"),
    ("holder-off-table", _with(holder=(0.0, -0.41)), "action['holder']: (0.000, -0.410) lies off"),
]


@pytest.fixture(scope="module")
def env():
    from cableroute.envs.routing import CableRoutingEnv

    e = CableRoutingEnv("default", width=64, height=48, depth_noise=False)
    e.reset(seed=0)
    yield e
    e.close()


@pytest.mark.parametrize("case", ACTIONS, ids=[c[0] for c in ACTIONS])
def test_bad_actions_refused_before_anything_moves(case, env):
    _, action, phrase = case
    steps, nodes = env._steps, env.task.true_nodes().copy()
    with pytest.raises(PrimitiveError, match=re.escape(phrase)) as e:
        env.step(action)
    assert "\n" not in str(e.value)
    assert env._steps == steps
    assert np.array_equal(env.task.true_nodes(), nodes)


def test_step_after_the_episode_ended_is_refused():
    """Stepping on after ``truncated`` (or ``terminated``) went on moving the cable and could
    pay the goal's reward again; it is refused until ``reset``."""
    from cableroute.envs.routing import CableRoutingEnv

    env = CableRoutingEnv("default", width=64, height=48, depth_noise=False, max_steps=1)
    try:
        env.reset(seed=0)
        stretch = {"kind": 0, "pick": (-0.1, 0.0), "place": (-0.1, 0.05)}
        *_, truncated, _ = env.step(stretch)
        assert truncated
        nodes = env.task.true_nodes().copy()
        with pytest.raises(PrimitiveError, match="the episode has ended") as e:
            env.step(stretch)
        assert "\n" not in str(e.value)
        assert env._steps == 1 and np.array_equal(env.task.true_nodes(), nodes)
        env.reset(seed=0)
        env.step(stretch)  # a new episode steps again
    finally:
        env.close()
