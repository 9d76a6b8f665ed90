"""Shared pytest configuration: hypothesis profiles.

Profiles (selected by the environment variable ``HYPOTHESIS_PROFILE``; the Makefile exports ``ci``
when ``CI`` is set and ``dev`` otherwise):

- ``dev`` (default): 50 examples per property, random seeds (a failing example is kept in the local
  ``.hypothesis`` database and replayed first).
- ``ci``: 40 examples, ``derandomize=True`` so every CI run explores the same examples.
- ``smoke`` (opt-in): 10 examples without shrinking, for a quick look at a kernel in progress.

Both use ``deadline=None``: the first call of a numba kernel includes its JIT compilation, which
would otherwise trip hypothesis' per-example deadline and make the run flaky.
"""

import os

from hypothesis import HealthCheck, Phase, settings

_COMMON = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow],
    "report_multiple_bugs": False,  # shrink one failure per test: bounded run time while kernels are wrong
}

settings.register_profile("dev", max_examples=50, **_COMMON)
settings.register_profile("ci", max_examples=40, derandomize=True, print_blob=True, **_COMMON)
# a quick look while kernels are being written: few examples and no shrinking
settings.register_profile("smoke", max_examples=10, phases=[Phase.explicit, Phase.reuse, Phase.generate], **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
