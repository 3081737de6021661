"""Cable presets modelled on the cables of the paper's Table II (pure data, no simulator).

Each preset is a :class:`CableSpec`. ``young`` is the Young's modulus (Pa) of MuJoCo's elastic
rod; the bending stiffness is ``E * I`` with ``I = pi r^4 / 4`` for the circular section, the
twist stiffness ``G * J`` with ``G = E / (2 (1 + poisson))`` and ``J = pi r^4 / 2``.
See docs/cables.md for the table of derived stiffnesses and how resolution trades accuracy for speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class CableSpec:
    """Physical and visual parameters of a simulated cable.

    Attributes:
        name: preset name.
        length: rest length, m.
        radius: cross-section radius, m.
        mass: total mass, kg.
        young: Young's modulus of the elastic rod, Pa.
        poisson: Poisson ratio (sets the shear/twist modulus).
        damping: Rayleigh damping of the rod's elasticity, s.
        friction: sliding friction coefficient against table and fixtures.
        color: RGB in [0, 1].
        vertices: number of simulated vertices (resolution); N=50 estimation nodes are resampled
            from these.
        max_tension: the largest tension the robots may pull this cable with, N: a holding
            arm's tension stop never exceeds it (a user's rating for their cable; None: the
            execution's own limits, :class:`~cableroute.execution.config.ExecutionConfig`).
    """

    name: str
    length: float = 0.8
    radius: float = 0.006
    mass: float = 0.06
    young: float = 4.0e5
    poisson: float = 0.3
    damping: float = 0.002
    friction: float = 0.6
    color: RGB = (0.85, 0.08, 0.08)
    vertices: int = 41
    max_tension: float | None = None

    @property
    def bending_stiffness(self) -> float:
        """E*I in N m^2."""
        return self.young * math.pi * self.radius**4 / 4.0

    @property
    def twist_stiffness(self) -> float:
        """G*J in N m^2."""
        shear = self.young / (2.0 * (1.0 + self.poisson))
        return shear * math.pi * self.radius**4 / 2.0

    @property
    def edge_length(self) -> float:
        """Rest length of one simulated edge, m."""
        return self.length / (self.vertices - 1)

    def with_resolution(self, vertices: int) -> CableSpec:
        """Same cable simulated with another number of vertices."""
        return replace(self, vertices=vertices)


_THICK = dict(length=0.8, radius=0.006, mass=0.06, young=4.0e5, friction=0.6)

PRESETS: dict[str, CableSpec] = {
    "rope-red": CableSpec("rope-red", color=(0.85, 0.08, 0.08), **_THICK),
    "rope-pink": CableSpec("rope-pink", color=(0.95, 0.45, 0.70), **_THICK),
    "rope-lime": CableSpec("rope-lime", color=(0.60, 0.90, 0.15), **_THICK),
    "rope-orange": CableSpec("rope-orange", color=(0.98, 0.50, 0.08), **_THICK),
    "rope-blue": CableSpec("rope-blue", color=(0.10, 0.25, 0.85), **_THICK),
    "thin-rope-red": CableSpec(
        "thin-rope-red",
        length=0.8,
        radius=0.0035,
        mass=0.025,
        young=4.0e5,
        damping=0.02,
        friction=0.5,
        color=(0.80, 0.10, 0.10),
        max_tension=5.0,
    ),
    "usb-red": CableSpec(
        "usb-red",
        length=0.8,
        radius=0.0025,
        mass=0.03,
        young=6.0e7,
        poisson=0.35,
        friction=0.4,
        color=(0.75, 0.05, 0.08),
        max_tension=7.0,
    ),
}
"""The seven cables of the paper's Table II. The thin rope and the USB cable carry a rating
(``max_tension``): at the force-limited arms' 12 N they over-stretch (docs/decisions.md, "Cable
ratings"). The thin rope's rod is damped 10x more than the default: with 0.002 s it yields
near 5 N, a numerical instability (docs/cables.md, "Stretch under tension")."""

DEFAULT_PRESET = "rope-red"


def get_preset(name: str) -> CableSpec:
    """Return the preset called ``name``; raises KeyError listing the known presets."""
    try:
        return PRESETS[name]
    except KeyError:
        raise KeyError(
            f"unknown cable preset {name!r}; known presets: {', '.join(PRESETS)}"
        ) from None


__all__ = ["CableSpec", "PRESETS", "DEFAULT_PRESET", "get_preset"]
