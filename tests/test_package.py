"""The package as users meet it: shipped data, a light kernel package, and a clean source tree.

- every package folder is listed in ``pyproject.toml`` (listed, not discovered, because of the
  ``cases/`` data package) and the shipped data is found through :mod:`scabench.resources`;
- importing :mod:`reference_impl` pulls in none of the harness and changes no numba setting;
- commands run in a checkout leave ``git status`` as it was: their files go under ``--out`` and
  the per-user folders.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import reference_impl
import scabench
from scabench import resources
from scabench.cli import main

REPO_ROOT = Path(__file__).resolve().parent.parent
#: Generous: a command may compile kernels first (minutes on a loaded 2-core machine).
SUBPROCESS_TIMEOUT_S = 1200
#: What ``import reference_impl`` must not import.
HEAVY_MODULES = ("scabench", "pandas", "trimesh", "fcl", "coal", "mujoco", "matplotlib", "hypothesis")


def _package_folders(root: Path, top: str) -> set[str]:
    return {".".join(p.parent.relative_to(root).parts) for p in (root / top).rglob("__init__.py")
            if "__pycache__" not in p.parts}


def test_every_package_folder_is_listed_in_pyproject():
    config = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = _package_folders(REPO_ROOT, "scabench") | _package_folders(REPO_ROOT, "reference_impl")
    assert found - listed == set(), "add these packages to [tool.setuptools] packages in pyproject.toml"
    assert config["package-dir"][resources.SHIPPED_PACKAGE] == "cases"
    assert resources.SHIPPED_PACKAGE in listed


def test_shipped_data_is_found_through_the_data_package():
    root = resources.shipped_root()
    assert resources.humanoid_model() == root / "humanoid.toml" and resources.humanoid_model().is_file()
    assert resources.clips_registry().is_file()
    families = sorted(p.name for p in resources.families_dir().glob("*.toml"))
    assert families == sorted(p.name for p in (REPO_ROOT / "cases" / "families").glob("*.toml"))
    assert len(families) == 10
    assert sorted(resources.skeleton_maps_dir().glob("*.toml"))
    if resources.checkout_root() is not None:  # an editable install maps the package onto cases/
        assert root.resolve() == (REPO_ROOT / "cases").resolve()


def test_versions_have_one_source():
    assert scabench.__version__ == reference_impl.__version__
    pyproject = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert scabench.__version__ == pyproject


def test_version_flag_prints_the_versions(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    lines = dict(line.split(" ", 1) for line in capsys.readouterr().out.splitlines())
    assert lines["scabench"] == scabench.__version__
    assert lines["reference_impl"] == reference_impl.__version__
    import numba
    import numpy

    assert lines["numpy"] == numpy.__version__ and lines["numba"] == numba.__version__
    assert {"coal", "python-fcl", "mujoco"} <= set(lines)


def test_backends_json_lists_every_backend(capsys):
    from scabench.backends import available_backends

    assert main(["backends", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["scabench"] == scabench.__version__
    rows = {row["name"]: row for row in data["backends"]}
    assert set(rows) == set(available_backends())
    assert rows["reference"]["available"] is True and rows["reference"]["reason"] is None
    for row in rows.values():
        assert set(row) == {"name", "available", "version", "reason"}
        assert row["available"] or row["reason"]


_PROBE = """
import json, os, sys
import numba
before = numba.config.CACHE_DIR
env_before = os.environ.get("NUMBA_CACHE_DIR")
import reference_impl as ri
from reference_impl._kernels import cache_dir
d = ri.signed_distance(ri.Sphere([0.0, 0.0, 0.0], 0.5), ri.Sphere([2.0, 0.0, 0.0], 0.25)).distance
print(json.dumps({"heavy": sorted(m for m in {heavy!r} if m in sys.modules),
                  "cache_before": before, "cache_after": numba.config.CACHE_DIR,
                  "env_before": env_before, "env_after": os.environ.get("NUMBA_CACHE_DIR"),
                  "kernel_cache": cache_dir(), "distance": d}))
"""


def _probe(env: dict) -> dict:
    code = _PROBE.replace("{heavy!r}", repr(HEAVY_MODULES))
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(os.sep), env=env, capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT_S)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _kernel_cache_env() -> dict:
    """The environment with the kernels' current cache kept (so that nothing compiles again)."""
    env = dict(os.environ)
    from reference_impl._kernels import cache_dir

    env["SCABENCH_NUMBA_CACHE"] = str(Path(cache_dir()).parent)
    return env


def test_the_input_checks_kernel_caches_outside_the_package(tmp_path):
    """The compiled input check of packed volumes (``reference_impl._check``, outside the kernels'
    folder) is cached beside the kernels, not in ``__pycache__`` of the package."""
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env["SCABENCH_NUMBA_CACHE"] = str(tmp_path / "cache")
    package = Path(reference_impl.__file__).resolve().parent
    before = {p: p.stat().st_mtime_ns for p in package.rglob("*.nb[ic]")}
    code = ("import numpy as np\nfrom reference_impl._check import check_volume_rows\n"
            "V = np.zeros((1, 21)); V[0, 3] = 0.1\ncheck_volume_rows('v', V)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(os.sep), env=env, capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT_S)
    assert out.returncode == 0, out.stderr
    assert list((tmp_path / "cache").rglob("_check*.nbi")), sorted(p.name for p in (tmp_path / "cache").rglob("*"))
    after = {p: p.stat().st_mtime_ns for p in package.rglob("*.nb[ic]")}
    assert {p for p in after if before.get(p) != after[p]} == set()


def test_a_second_copy_of_the_package_caches_outside_its_source_tree(tmp_path):
    """Two copies of the package in one process (a checkout beside an installed copy): each copy's kernels
    are cached in the kernel cache, neither in ``__pycache__`` of its own folder."""
    package = Path(reference_impl.__file__).resolve().parent
    twin = tmp_path / "twin" / "reference_twin"
    shutil.copytree(package, twin, ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env["SCABENCH_NUMBA_CACHE"] = str(tmp_path / "cache")
    code = ("import sys\nimport numpy as np\nimport reference_impl\n"
            f"sys.path.insert(0, {str(twin.parent)!r})\n"
            "from reference_twin._check import check_volume_rows\n"
            "V = np.zeros((1, 21)); V[0, 3] = 0.1\ncheck_volume_rows('v', V)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(os.sep), env=env, capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT_S)
    assert out.returncode == 0, out.stderr
    assert list((tmp_path / "cache").rglob("_check*.nbi")), sorted(p.name for p in (tmp_path / "cache").rglob("*"))
    assert list(twin.rglob("*.nb[ic]")) == []


def test_reference_impl_imports_alone_and_leaves_numba_settings_alone(tmp_path):
    env = _kernel_cache_env()
    env.pop("NUMBA_CACHE_DIR", None)
    unset = _probe(env)
    assert unset["heavy"] == []
    assert unset["distance"] == pytest.approx(1.25, abs=1e-12)
    assert unset["cache_after"] == unset["cache_before"] == ""
    # numba's variable is only ever set as a fallback default, to the kernels' own folder
    assert unset["env_after"] in (None, unset["kernel_cache"])

    env["NUMBA_CACHE_DIR"] = str(tmp_path / "user-numba")
    user = _probe(env)
    assert user["heavy"] == []
    assert user["env_after"] == user["env_before"] == str(tmp_path / "user-numba")
    assert user["cache_after"] == user["cache_before"] == str(tmp_path / "user-numba")


def test_kernel_cache_follows_the_users_numba_variable(tmp_path):
    env = dict(os.environ)
    env.pop("SCABENCH_NUMBA_CACHE", None)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "user-numba")
    code = "from reference_impl._kernels import cache_dir; print(cache_dir())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                         timeout=SUBPROCESS_TIMEOUT_S)
    assert Path(out.stdout.strip()).parent == tmp_path / "user-numba" / "scabench"


def test_default_families_include_the_users_found_cases(tmp_path, monkeypatch):
    monkeypatch.setenv(resources.DATA_DIR_ENV_VAR, str(tmp_path))
    from scabench.verify.cases import default_family_paths, load_family
    from scabench.verify.found import save_found_case

    shipped = default_family_paths()
    assert all(p.parent in (resources.families_dir(), resources.shipped_found_dir()) for p in shipped)
    a, b = reference_impl.Sphere([0.0, 0.0, 0.0], 0.5), reference_impl.Sphere([2.0, 0.0, 0.0], 0.25)
    path = save_found_case("probe", "1.0", ("sphere", "sphere"), "probe: a case", a, b, {"error": 0.5})
    assert path.parent == tmp_path / "found"
    assert default_family_paths() == shipped + [path]
    assert [c.case_id for c in load_family(path).special] == ["found-probe-sphere-sphere/special/probe: a case"]
    assert default_family_paths(include_found=False) == sorted(resources.families_dir().glob("*.toml"))


def _git_status() -> str:
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all", "--ignored"], cwd=REPO_ROOT,
                          capture_output=True, text=True, check=True, timeout=60).stdout


def _ignored_outputs(status: str) -> set[str]:
    """Ignored paths that commands could create (caches of pytest, numba, build trees excluded)."""
    skip = (".venv/", ".pytest_cache/", "__pycache__/", ".ruff_cache/", ".benchmarks/", "build/", ".egg-info/")
    return {line for line in status.splitlines() if not any(s in line for s in skip)}


@pytest.mark.skipif(shutil.which("git") is None or not (REPO_ROOT / ".git").exists(), reason="not a git checkout")
def test_commands_in_a_checkout_leave_the_source_tree_clean(tmp_path):
    before = _git_status()
    env = _kernel_cache_env()
    env.pop("HYPOTHESIS_STORAGE_DIRECTORY", None)
    env.pop(resources.DATA_DIR_ENV_VAR, None)
    env.pop(resources.CACHE_DIR_ENV_VAR, None)
    env["XDG_DATA_HOME"] = str(tmp_path / "data-home")  # the defaults, moved out of the real home
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache-home")
    env["PYTHONPATH"] = str(REPO_ROOT)  # examples/ is found from the working folder
    scabench_cmd = [sys.executable, "-m", "scabench.cli"]
    # a backend whose properties fail: its counterexamples are saved
    props = subprocess.run(scabench_cmd + ["properties", "--backend", "examples.naive_backend:make_backend",
                                           "--pair", "capsule-ellipsoid", "--property", "witness", "--budget", "5",
                                           "--out", str(tmp_path / "properties"), "--in-process", "--no-progress"],
                           cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S)
    assert props.returncode == 1, props.stderr  # the naive backend fails the witness property
    assert (tmp_path / "properties" / "properties.csv").is_file()
    saved = sorted((tmp_path / "data-home" / "scabench" / "found").glob("*.toml"))
    assert [p.name for p in saved] == ["naive-spheres__capsule-ellipsoid.toml"]
    # hypothesis' own files would go to the user cache; the searches draw nothing from the source code,
    # so it writes no cache of constants either: the check below covers both
    # a report-like run: the accuracy tables of one family and of the saved counterexample
    family = REPO_ROOT / "cases" / "families" / "capsule-ellipsoid.toml"  # one kernel group to compile
    acc = subprocess.run(scabench_cmd + ["accuracy", "--cases", str(family), *map(str, saved), "--backends", "coal",
                                         "--per-category", "1", "--workers", "1", "--out", str(tmp_path / "accuracy"),
                                         "--no-progress"],
                         cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S)
    assert acc.returncode == 0, acc.stderr
    rows = (tmp_path / "accuracy" / "accuracy.csv").read_text()
    assert "found-naive-spheres-capsule-ellipsoid/special/" in rows
    after = _git_status()
    assert _ignored_outputs(after) == _ignored_outputs(before), f"new files in the source tree:\n{after}"
