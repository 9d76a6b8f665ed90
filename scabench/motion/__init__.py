"""The dance-level case study: motion capture replayed on the simulated humanoid.

Owns the data path and clip registry (:mod:`.data`), motion capture files and skeleton maps
(:mod:`.mocap`), the humanoid model, kinematics, IK and retargeting (:mod:`.humanoid`), the
avoidance readings of the paper and their metrics (:mod:`.dance`, :mod:`.metrics`), and the study's
work units (:mod:`.dance_units`).

May import :mod:`reference_impl`'s public API, :mod:`scabench.runs` and the shared top-level
modules; nothing from :mod:`scabench.verify`, :mod:`scabench.perf` or :mod:`scabench.report`.
"""
