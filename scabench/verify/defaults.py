"""The verifiers' defaults and names that the command line shows: time limits, budgets, properties.

Light on purpose (no numba, pandas or hypothesis), so that building the command-line parser, and
``scabench --help``, does not load the verifiers.
"""

__all__ = ["ACCURACY_PEERS", "DEFAULT_CALL_TIMEOUT_S", "WARM_UP_TIMEOUT_S", "DEFAULT_TIME_LIMIT_S", "PROPERTIES", "DEFAULT_BUDGET"]

#: A single backend query running longer than this (seconds) is reported as hung (after the
#: warm-up, one query of the built-in backends takes microseconds to milliseconds).
DEFAULT_CALL_TIMEOUT_S = 5.0
#: The first queries of each pair type (library start-up) get this long (seconds) by default.
WARM_UP_TIMEOUT_S = 60.0
#: Wall-clock budget of one hunt (one backend, one pair type), seconds. At the default example
#: budget a hunt of a built-in backend takes a few seconds; this only stops a pathological one.
DEFAULT_TIME_LIMIT_S = 120.0
#: The conformance properties, in table order.
PROPERTIES = ("symmetry", "sign", "rigid_motion", "lipschitz", "witness", "zero_length_capsule")
#: Default hypothesis examples per property and pair type.
DEFAULT_BUDGET = 100
#: The peers ``scabench accuracy`` and the report compare with the reference, in table order: every
#: library's primitives, and coal's and FCL's hulls and meshes at three tessellation levels (the
#: error-against-resolution study); the other libraries' hulls at one level.
ACCURACY_PEERS = (
    "paper", "fcl", "fcl-unsigned", "coal", "mujoco", "pybullet", "drake",
    "distance3d-gjk", "distance3d-gjk-epa", "distance3d-gjk-mpr",
    "coal-hull@coarse", "coal-hull@medium", "coal-hull@fine",
    "coal-mesh@coarse", "coal-mesh@medium", "coal-mesh@fine",
    "fcl-hull@coarse", "fcl-hull@medium", "fcl-hull@fine",
    "fcl-mesh@coarse", "fcl-mesh@medium", "fcl-mesh@fine",
    "pybullet-hull@medium", "drake-hull@medium", "distance3d-hull@medium",
)
