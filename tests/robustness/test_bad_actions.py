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
