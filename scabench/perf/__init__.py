"""Performance: the report's timing table and the CI gate on kernel/coal ratios.

Owns the in-process timing of the batch kernels next to coal (:mod:`.timing`) and the benchmark
check against the committed baseline (:mod:`.benchcheck`). Ratios, not absolute times, are
tracked, because a ratio measured in one process survives a noisy, shared machine.

May import :mod:`reference_impl`, :mod:`scabench.backends`, :mod:`scabench.verify` and the shared
top-level modules; nothing from :mod:`scabench.report`.
"""
