"""The report's legend of backends: what each name in the tables is.

Built from the registry and each backend's own attributes (``version``, ``method``, ``info``,
``level``, ``supports``), so a backend added to the registry appears without an edit here; what a
run measured (which pairs got a signed answer when they penetrate, the tessellations' Hausdorff
errors) comes from its accuracy table.
"""

from __future__ import annotations

import functools

import pandas as pd

__all__ = ["backend_legend", "describe_method", "supported_pairs", "level_vertices"]


@functools.lru_cache(maxsize=32)
def level_vertices(level: str) -> tuple[int, int]:
    """Vertices of a tessellation at ``level``: (closed ellipsoid or sphere, swept shape with a band).

    Counted on the tessellation module's own meshes of a unit sphere and a unit capsule.
    """
    from scabench.backends.tessellation import local_mesh

    return (len(local_mesh((1.0, 1.0, 1.0), 0.0, level).vertices),
            len(local_mesh((1.0, 1.0, 1.0), 1.0, level).vertices))


def _doc_line(obj) -> str:
    doc = (type(obj).__doc__ or "").strip()
    return doc.split("\n\n")[0].replace("\n", " ").replace("``", "").strip() if doc else ""


def describe_method(backend) -> str:
    """What ``backend`` computes, in one line.

    Its ``method`` attribute when set; else, for a tessellated backend (``info["tessellation"]``), the
    library geometry and the grid; else ``info["method"]``; else the first paragraph of its class
    docstring (for a wrapped user backend, the wrapped object's).
    """
    explicit = getattr(backend, "method", "")
    if explicit:
        return str(explicit)
    info = getattr(backend, "info", None) or {}
    if "tessellation" in info:
        geometry = info.get("geometry", "mesh")
        hull = getattr(backend, "hull", None)
        if hull is None:
            hull = "hull" in str(backend.name) or "Convex" in geometry or "hull" in geometry
        what = "GJK/EPA on the convex hull" if hull else "BVH triangle mesh (unsigned inside)"
        grid = ""
        if "n_around" in info and "n_lat" in info:
            grid = f" of an inscribed {info['n_around']} x {2 * info['n_lat']} tessellation"
        return f"{what} ({geometry}){grid}"
    if info.get("method") == "exact":
        return "exact signed distance (this package's kernels: closed forms and certified searches)"
    if "method" in info:
        return str(info["method"])
    inner = getattr(backend, "inner", None)
    line = _doc_line(inner if inner is not None else backend)
    if "enable_signed_distance" in info:
        line += f" enable_signed_distance={info['enable_signed_distance']}."
    return line or "not described"


def supported_pairs(backend, pairs) -> str:
    """Which of ``pairs`` (``(kind_a, kind_b)``) the backend models, in words."""
    yes = [p for p in pairs if backend.supports(*p)]
    if len(yes) == len(pairs):
        return f"all {len(pairs)} pair types"
    if not yes:
        return "none"
    missing = [p for p in pairs if p not in yes]
    kinds = sorted({k for p in pairs for k in p})
    for kind in kinds:
        with_kind = [p for p in pairs if kind in p]
        if set(missing) == set(with_kind):
            return f"{len(yes)} of {len(pairs)}: all without {kind.replace('_', ' ')}"
    from scabench.report.summary import short_pair

    return f"{len(yes)} of {len(pairs)}; not " + ", ".join(short_pair(f"{a}-{b}") for a, b in missing)


def _signed_measured(rows: pd.DataFrame) -> str:
    """Of the supported penetrating cases, how many got a signed (negative-capable) answer."""
    pen = rows[(rows["reference_distance"] < 0) & (rows["status"] != "unsupported")]
    if not len(pen):
        return "no penetrating case supported"
    ok = int((pen["status"] == "ok").sum())
    if ok == len(pen):
        return "yes"
    if ok == 0:
        return f"no (0 of {len(pen)} penetrating cases)"
    return f"partly ({ok} of {len(pen)} penetrating cases)"


def _tessellation(backend, rows: pd.DataFrame | None) -> str:
    info = getattr(backend, "info", None) or {}
    level = info.get("tessellation") or getattr(backend, "level", None)
    if not level:
        return "none (exact primitives)" if backend is not None else ""
    try:
        closed, swept = level_vertices(str(level))
        text = f"{level}: {closed} vertices (sphere, ellipsoid), {swept} (capsules)"
    except ValueError:
        text = str(level)
    if rows is not None and {"hausdorff_a", "hausdorff_b"}.issubset(rows.columns):
        h = pd.concat([rows["hausdorff_a"], rows["hausdorff_b"]]).astype(float).dropna()
        if len(h):
            text += f"; Hausdorff error per shape: median {1e3 * h.median():.2g} mm, max {1e3 * h.max():.2g} mm"
    return text


def backend_legend(names, accuracy: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per backend name: library and version, what it computes, signed or not, tessellation,
    supported pair types.

    Parameters
    ----------
    names : iterable of str
        Backend names as the tables spell them (``coal-hull@medium``, a user ``module:factory``).
    accuracy : DataFrame, optional
        ``accuracy.csv`` of the run: gives the version a backend ran with when it cannot be built here,
        the measured "signed" column and the tessellations' Hausdorff errors.

    Returns
    -------
    DataFrame
        Columns ``backend``, ``library``, ``computes``, ``signed``, ``tessellation``, ``supports``.
    """
    import reference_impl as ri
    from scabench.backends import BackendUnavailable, get_backend

    pairs = [tuple(p) for p in ri.PAIR_KINDS]
    rows = []
    for name in dict.fromkeys(str(n) for n in names):
        sub = accuracy[accuracy["backend"].astype(str) == name] if accuracy is not None and len(accuracy) else None
        try:
            backend = get_backend(name)
        except (BackendUnavailable, ValueError) as exc:
            backend, why = None, str(exc)
        version = backend.version if backend is not None else None
        if sub is not None and len(sub) and "version" in sub.columns:
            version = str(sub["version"].iloc[0])  # what the run used, not what is installed now
        if sub is not None and len(sub) and "reference_distance" in sub.columns:
            signed = _signed_measured(sub)
        elif backend is not None:
            signed = "yes" if getattr(backend, "signed", True) else "no"
        else:
            signed = ""
        rows.append({
            "backend": name,
            "library": version or "unknown",
            "computes": describe_method(backend) if backend is not None else f"not available here ({why})",
            "signed": signed,
            "tessellation": _tessellation(backend, sub) if backend is not None else "",
            "supports": supported_pairs(backend, pairs) if backend is not None else _supports_from_rows(sub, pairs),
        })
    return pd.DataFrame(rows, columns=["backend", "library", "computes", "signed", "tessellation", "supports"])


def _supports_from_rows(rows, pairs) -> str:
    if rows is None or not len(rows):
        return ""
    ok = rows[rows["status"] != "unsupported"]["pair"].astype(str).unique()
    return f"{len(ok)} of {len(pairs)} pair types (as run)"
