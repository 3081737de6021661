"""cableroute: robotic cable routing with spatial representation.

The top-level package imports nothing heavy (no MuJoCo, no torch); import the parts you need:
``cableroute.core`` (spatial state, planner, interfaces), ``cableroute.scenario``,
``cableroute.sim`` (MuJoCo), ``cableroute.perception``, ``cableroute.primitives``, ...
"""

from __future__ import annotations

__version__ = "0.3.0.dev0"

from cableroute.core.errors import (
    CableRouteError,
    PerceptionError,
    PlanningError,
    PrimitiveError,
    ScenarioError,
    SimulationError,
)

__all__ = [
    "__version__",
    "CableRouteError",
    "PerceptionError",
    "PlanningError",
    "PrimitiveError",
    "ScenarioError",
    "SimulationError",
]
