"""Gymnasium environments, registered by versioned id when this package is imported.

``gymnasium.make("cableroute/CableRouting-v0", scenario="default")`` builds a routing task whose
observation is the RGB-D image and whose action is one manipulation primitive.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENV_ID = "cableroute/CableRouting-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="cableroute.envs.routing:CableRoutingEnv")

__all__ = ["ENV_ID"]
