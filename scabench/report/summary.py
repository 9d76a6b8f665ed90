"""The numbers of the report's summary, computed from the run's tables (analysis, not presentation).

Every figure of the summary is a reduction of a table the report also shows, so the tests can check
one against the other: :func:`accuracy_table` condenses ``accuracy.csv`` to one row per backend and
pair type, :func:`peer_matrix` is its worst error and sign errors pivoted, :func:`speed_ratios` reads
the same-run performance table, :func:`claims_overview` counts the claim verdicts of
:func:`scabench.report.claims.dance_claims`.

Distances and errors are in mm, times in µs (harness per call) or ns (performance table).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["REFERENCE", "PAIR_ABBREVIATIONS", "short_pair", "accuracy_table", "peer_matrix", "speed_ratios",
           "speed_sentence", "claims_overview", "independent_agreement"]

#: The backend every error is measured against (its own error is zero by definition).
REFERENCE = "reference"
#: Shape kinds abbreviated in the summary's matrix header.
PAIR_ABBREVIATIONS = {"sphere": "S", "capsule": "C", "ellipsoid": "E", "elliptical_capsule": "EC"}


def short_pair(pair: str) -> str:
    """``capsule-elliptical_capsule`` -> ``C-EC`` (:data:`PAIR_ABBREVIATIONS`; unknown kinds kept)."""
    kinds = {k: v for k, v in sorted(PAIR_ABBREVIATIONS.items(), key=lambda kv: -len(kv[0]))}
    out, rest = [], str(pair)
    while rest:
        for kind, abbr in kinds.items():
            if rest.startswith(kind) and (len(rest) == len(kind) or rest[len(kind)] == "-"):
                out.append(abbr)
                rest = rest[len(kind) + 1:]
                break
        else:
            return str(pair)
    return "-".join(out)


def accuracy_table(accuracy: pd.DataFrame | None, include_reference: bool = False) -> pd.DataFrame:
    """One row per backend and pair type, over every distance category.

    Parameters
    ----------
    accuracy : DataFrame
        ``accuracy.csv``: one row per case and backend with ``status``, ``abs_error`` (m),
        ``sign_agrees`` and ``time_s``.
    include_reference : bool
        Keep the reference's own rows (zero error by definition).

    Returns
    -------
    DataFrame
        Columns ``backend``, ``pair``, ``cases``, ``supported_pct`` (cases not marked unsupported, %),
        ``answered`` (cases with a signed distance), ``worst_error_mm``, ``median_error_mm`` (over the
        answered cases), ``sign_errors`` (answered cases whose sign differs from the reference's where
        the reference is not within the sign tolerance of 0) and ``median_time_us`` (harness per call,
        answered cases); the numbers are NaN where nothing was answered. Rows in the order backends
        first appear in ``accuracy``.
    """
    cols = ["backend", "pair", "cases", "supported_pct", "answered", "worst_error_mm", "median_error_mm",
            "sign_errors", "median_time_us"]
    if accuracy is None or not len(accuracy):
        return pd.DataFrame(columns=cols)
    a = accuracy if include_reference else accuracy[accuracy["backend"].astype(str) != REFERENCE]
    order = list(dict.fromkeys(a["backend"].astype(str)))
    rows = []
    for (backend, pair), g in a.groupby([a["backend"].astype(str), a["pair"].astype(str)], sort=False):
        ok = g[g["status"] == "ok"]
        err = ok["abs_error"].astype(float).to_numpy()
        times = ok["time_s"].astype(float).to_numpy() if "time_s" in ok else np.array([])
        times = times[np.isfinite(times)]
        signs = ok["sign_agrees"].dropna().astype(bool)
        rows.append({"backend": backend, "pair": pair, "cases": len(g),
                     "supported_pct": 100.0 * float((g["status"] != "unsupported").mean()),
                     "answered": len(ok),
                     "worst_error_mm": 1e3 * float(err.max()) if len(err) else np.nan,
                     "median_error_mm": 1e3 * float(np.median(err)) if len(err) else np.nan,
                     "sign_errors": int((~signs).sum()) if len(ok) else np.nan,
                     "median_time_us": 1e6 * float(np.median(times)) if len(times) else np.nan})
    out = pd.DataFrame(rows, columns=cols)
    out["_o"] = out["backend"].map({b: i for i, b in enumerate(order)})
    return out.sort_values(["_o", "pair"], kind="stable").drop(columns="_o").reset_index(drop=True)


def peer_matrix(table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The worst error (mm) and the sign errors of :func:`accuracy_table`, backend x pair type.

    Returns
    -------
    worst_mm, sign_errors : DataFrame
        Index backend (in the table's order), columns pair type; NaN where the backend answered no case
        of the pair type.
    """
    if table is None or not len(table):
        return pd.DataFrame(), pd.DataFrame()
    order = list(dict.fromkeys(table["backend"]))
    pairs = sorted(table["pair"].unique())
    worst = table.pivot(index="backend", columns="pair", values="worst_error_mm").reindex(index=order, columns=pairs)
    signs = table.pivot(index="backend", columns="pair", values="sign_errors").reindex(index=order, columns=pairs)
    return worst, signs


def independent_agreement(table: pd.DataFrame, libraries: dict | None = None) -> pd.DataFrame:
    """Per pair type, the independent backend closest to the reference in the worst case.

    Parameters
    ----------
    table : DataFrame
        :func:`accuracy_table`.
    libraries : dict, optional
        backend -> library name; backends of the reference's own package (the paper variant) are
        left out when their library starts with ``reference_impl``.

    Returns
    -------
    DataFrame
        Columns ``pair``, ``backend``, ``worst_error_mm`` (the smallest worst error of any answering
        independent backend), ``answered``.
    """
    if table is None or not len(table):
        return pd.DataFrame(columns=["pair", "backend", "worst_error_mm", "answered"])
    libraries = libraries or {}
    own = {b for b, lib in libraries.items() if str(lib).startswith("reference_impl")}
    t = table[~table["backend"].isin(own | {REFERENCE}) & table["worst_error_mm"].notna()]
    rows = []
    for pair, g in t.groupby("pair", sort=True):
        best = g.loc[g["worst_error_mm"].idxmin()]
        rows.append({"pair": pair, "backend": best["backend"], "worst_error_mm": float(best["worst_error_mm"]),
                     "answered": int(best["answered"])})
    return pd.DataFrame(rows, columns=["pair", "backend", "worst_error_mm", "answered"])


def speed_ratios(perf: pd.DataFrame | None) -> pd.DataFrame:
    """The exact kernels against coal, per pair type, from the same-run performance table.

    Returns
    -------
    DataFrame
        Columns ``pair``, ``kernel_ns``, ``coal_ns`` (raw coal call), ``kernel_over_coal`` (< 1: the
        kernel is faster), ``paper_ns``; pair types coal has no primitive for keep NaN in the coal
        columns.
    """
    cols = ["pair", "kernel_ns", "coal_ns", "kernel_over_coal", "paper_ns"]
    if perf is None or not len(perf) or "kernel_ns_per_pair" not in perf:
        return pd.DataFrame(columns=cols)
    k = perf["kernel_ns_per_pair"].astype(float)
    c = perf["coal_ns_per_pair"].astype(float) if "coal_ns_per_pair" in perf else pd.Series(np.nan, index=perf.index)
    p = perf["paper_ns_per_pair"].astype(float) if "paper_ns_per_pair" in perf else pd.Series(np.nan, index=perf.index)
    return pd.DataFrame({"pair": perf["pair"].astype(str), "kernel_ns": k, "coal_ns": c, "kernel_over_coal": k / c,
                         "paper_ns": p})[cols]


def speed_sentence(ratios: pd.DataFrame) -> str:
    """One sentence: on how many pair types the kernel beats coal's per-call time, and the range."""
    r = ratios.dropna(subset=["kernel_over_coal"]) if ratios is not None and len(ratios) else pd.DataFrame()
    if not len(r):
        return "No same-run timing of coal: the kernels' speed is not compared."
    faster = r[r["kernel_over_coal"] < 1.0]
    slower = r[r["kernel_over_coal"] >= 1.0]
    text = (f"On {len(faster)} of the {len(r)} pair types coal has primitives for, one pair of the exact batch "
            f"kernels takes less time than one coal call")
    if len(faster):
        speedup = 1.0 / faster["kernel_over_coal"]
        text += f" ({speedup.min():.3g}x to {speedup.max():.3g}x faster)"
    text += "."
    if len(slower):
        text += " Slower: " + ", ".join(f"{short_pair(p)} ({x:.3g}x coal's time)"
                                        for p, x in zip(slower["pair"], slower["kernel_over_coal"], strict=True)) + "."
    missing = ratios[ratios["kernel_over_coal"].isna()]
    if len(missing):
        text += " Coal has no primitive for " + ", ".join(short_pair(p) for p in missing["pair"]) + "."
    return text


def claims_overview(claims: pd.DataFrame, scope: str = "arms_torso") -> pd.DataFrame:
    """Per claim and reading, in how many runs (clip x collision model) the claim holds in ``scope``.

    Parameters
    ----------
    claims : DataFrame
        :func:`scabench.report.claims.dance_claims`.

    Returns
    -------
    DataFrame
        Columns ``claim``, ``reading``, ``holds`` (runs where it holds), ``runs``, ``nothing_to_remove``
        (runs without a discontinuity to remove, joining claim only), ``holds_for_theta_col_deg``
        (the theta_col ranges of those runs, distinct values joined).
    """
    cols = ["claim", "reading", "holds", "runs", "nothing_to_remove", "holds_for_theta_col_deg"]
    if claims is None or not len(claims):
        return pd.DataFrame(columns=cols)
    c = claims[claims["scope"] == scope]
    rows = []
    for (claim, reading), g in c.groupby(["claim", "reading"], sort=False):
        rows.append({"claim": claim, "reading": reading, "holds": int((g["holds"] == "yes").sum()), "runs": len(g),
                     "nothing_to_remove": int((g["holds"] == "no discontinuity to remove").sum()),
                     "holds_for_theta_col_deg": "; ".join(dict.fromkeys(g["holds_for_theta_col_deg"].astype(str)))})
    return pd.DataFrame(rows, columns=cols)
