"""Long runs that can be trusted: resumable work units, the output-folder lock, process lifetimes.

Owns work units and their content keys (:mod:`.units`), the lock on an output folder
(:mod:`.lock`), worker processes that die with their parent and temporary folders
(:mod:`.lifecycle`), and compiling the kernels before workers start (:mod:`.warm_up`).

May import :mod:`reference_impl` and the shared top-level modules only.
"""
