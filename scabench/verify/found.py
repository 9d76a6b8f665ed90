"""Regression cases found by the hunter and the property runner.

They are saved in the user's data folder, :func:`scabench.resources.found_dir` (``$SCABENCH_DATA_DIR/found``
if set), never in the installed package or the source tree; a file of the same name shipped in
``cases/found/`` is the starting point of the saved one.

Each file is an ordinary case family (``schema_version``, ``name``, ``pair``) with no generator and
one ``[[special]]`` per counterexample, whose ``found`` table records the backend, its library
version, what was violated and by how much. The accuracy suite loads these files by default.
"""

from __future__ import annotations

from pathlib import Path

import tomli_w

from scabench import resources
from scabench._toml import read_toml
from scabench.atomic import atomic_write_text
from scabench.verify.cases import SCHEMA_VERSION, shape_to_dict

__all__ = ["save_found_case"]


def save_found_case(backend: str, version: str, pair: tuple[str, str], label: str, a, b, record: dict,
                    directory: str | Path | None = None) -> Path:
    """Add (or replace, by ``label``) a counterexample in ``<directory>/<backend>__<pair>.toml``.

    Parameters
    ----------
    backend, version : str
        Backend name and library version.
    pair : (str, str)
    label : str
        Name of the special case, e.g. ``"hunt: worst |error|"``.
    a, b : reference_impl.Shape
    record : dict
        Numbers to keep with it (error, distances, property, ...), JSON/TOML-serialisable.
    directory : path, optional
        Default :func:`scabench.resources.found_dir`.

    Returns
    -------
    path : Path
    """
    directory = Path(directory) if directory is not None else resources.found_dir()
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in backend)
    path = directory / f"{safe}__{pair[0]}-{pair[1]}.toml"
    shipped = resources.shipped_found_dir() / path.name
    start = path if path.exists() else shipped if shipped.is_file() else None
    content = read_toml(start) if start is not None else {
        "schema_version": SCHEMA_VERSION,
        "name": f"found-{safe}-{pair[0]}-{pair[1]}",
        "pair": list(pair),
        "description": f"Counterexamples for backend {backend} found by scabench hunt / properties.",
        "generator": {"per_category": 0},
        "special": [],
    }
    specials = [s for s in content.get("special", []) if s.get("name") != label]
    found = {"backend": backend, "version": version}
    found.update({k: (float(v) if isinstance(v, float) else v) for k, v in record.items()})
    specials.append({"name": label, "a": shape_to_dict(a), "b": shape_to_dict(b), "found": found})
    content["special"] = specials
    atomic_write_text(path, tomli_w.dumps(content))
    return path
