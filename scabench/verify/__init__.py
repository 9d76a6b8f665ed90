"""Verifying collision-distance implementations against the exact reference.

Owns the pair-case families (:mod:`.cases`) and the regression cases found by the hunter
(:mod:`.found`), the hypothesis strategies (:mod:`.strategies`), the independent surface checks
(:mod:`.overlap`), the watched worker every peer call runs in (:mod:`.watchdog`), and the three
verifiers: the accuracy suite (:mod:`.accuracy`), the counterexample hunter (:mod:`.hunt`) and
property conformance (:mod:`.properties`).

May import :mod:`reference_impl`, :mod:`scabench.backends`, :mod:`scabench.runs` and the shared
top-level modules; nothing from :mod:`scabench.motion`, :mod:`scabench.perf` or :mod:`scabench.report`.
"""
