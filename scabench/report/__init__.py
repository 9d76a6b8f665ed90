"""The report: what a run covers, the claims it tests, and the files a reader opens.

Owns the suite's plan (:mod:`.plan`), running it into a report folder with its manifest
(:mod:`.run`), the analysis of the paper's claims (:mod:`.claims`), the figures
(:mod:`.figures`) and the markdown/HTML rendering (:mod:`.render`).

The last stage before the command line: may import every other stage, and none imports it.
"""
