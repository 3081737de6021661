"""The core: the spatial state, the planner, the value types and every seam (pure numpy/scipy).

What a user with a real robot and camera needs without MuJoCo or torch:
:mod:`~cableroute.core.spatial` (the spatial state of paper Sec. IV-B),
:mod:`~cableroute.core.planning` (one sign flip per step, fixed end first),
:mod:`~cableroute.core.interfaces` (``Robot``, ``Camera``, ``StateSource``, ``MaskPredictor``,
``Policy``), :mod:`~cableroute.core.types`, :mod:`~cableroute.core.camera_model`,
:mod:`~cableroute.core.gripper`, :mod:`~cableroute.core.geometry`, :mod:`~cableroute.core.errors`.
"""
