"""``scabench run`` end to end: the report folder, its manifest, determinism, resume after a real
kill, refusal to overwrite, missing data, and a self-contained HTML page.

One quick run (``scabench run --quick``) is shared by the module; a second quick run checks
determinism, a killed-and-resumed subprocess run checks resume, and a run with no clips and coal
"uninstalled" checks missing data. The atomic writes and the unit store are tested on their own in
``tests/test_report_atomic.py``.
"""

from __future__ import annotations

import base64
import contextlib
import csv
import datetime as dt
import gzip
import hashlib
import json
import os
import platform
import re
import signal
import subprocess
import sys
import time
from html.parser import HTMLParser
from importlib import metadata
from pathlib import Path

import pytest
from cli_runs import quick_run_args, run_cli

from scabench.motion.data import CMU_CREDIT, load_clip_registry
from scabench.report.run import MANIFEST_KEYS, REPO_ROOT, TABLES, TIMING_COLUMNS
from scabench.verify.cases import default_family_paths
from scabench.verify.hunt import NOISE_M

PNG = b"\x89PNG\r\n\x1a\n"
QUICK_CLIP = "cmu_131_01_start_walk_stop"
FIGURES = ("fig1_humanoid", "fig3_arm_torso", "fig4_postures", "fig5_no_joining", "fig6_joining", "errors",
           "error_vs_resolution", "performance")
SECTIONS = ("The paper's claims, checked", "Accuracy against the exact reference", "Hunter findings",
            "Dance case study", "Performance (same run)", "Skipped")
#: Not a time limit on the run: only how long the kill test waits for the first finished units
#: before giving up (a first call after a kernel change includes numba's compilation).
WAIT_FOR_UNITS_S = 600






def _scabench_run(root: Path, name: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "scabench.cli", *quick_run_args(root, name, "--workers", "2", *extra)]


def _table_without_timing(path: Path) -> list[list[str]]:
    """The CSV's cells as written (no float parsing), timing columns removed."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return rows
    drop = {i for i, col in enumerate(rows[0]) if col in TIMING_COLUMNS[path.name]}
    return [[cell for i, cell in enumerate(row) if i not in drop] for row in rows]


#: FCL's signed GJK/EPA answer for one pair depends on the process's query history: the same pair
#: asked again gives another answer (3.6e-7 m on deep sphere-sphere pairs, see
#: tests/backends/test_fcl_history.py). Its rows may differ by this much; every other row must be
#: byte-identical. A hunt steers by the errors it sees, so its FCL row (and FCL's saved minimal case)
#: can be another pair altogether: only the identity columns are compared there.
HISTORY_DEPENDENT = {"fcl": 1e-6}
HUNT_IDENTITY = ("backend", "version", "pair", "examples")


def _within(backend: str, x: str, y: str) -> bool:
    if backend not in HISTORY_DEPENDENT:
        return False
    try:
        return abs(float(x) - float(y)) <= HISTORY_DEPENDENT[backend]
    except ValueError:
        return False


def _below_noise(columns: list[str], ra: list[str], rb: list[str]) -> bool:
    """A hunt whose worst error is below the hunter's noise floor in both runs found rounding only
    (e.g. the paper method on capsule pairs, where it is exact): which pair showed the largest
    rounding, 0 or 1 ulp, is not a result, and was seen to differ between a run inside pytest and one
    outside it. Such rows are compared on their identity columns."""
    i = columns.index("worst_abs_error")
    try:
        return max(float(ra[i]), float(rb[i])) < NOISE_M
    except ValueError:
        return False


def _assert_same_tables(a: Path, b: Path) -> None:
    for table in TABLES:
        rows_a, rows_b = _table_without_timing(a / table), _table_without_timing(b / table)
        assert rows_a[0] == rows_b[0], f"{table}: columns differ"
        assert len(rows_a) == len(rows_b), f"{table}: {len(rows_a)} vs {len(rows_b)} rows"
        backend = rows_a[0].index("backend") if "backend" in rows_a[0] else None
        for i, (ra, rb) in enumerate(zip(rows_a, rows_b, strict=True)):
            name = ra[backend] if backend is not None else ""
            steered = table == "hunt.csv" and (name in HISTORY_DEPENDENT or _below_noise(rows_a[0], ra, rb))
            differing = [(col, x, y) for col, x, y in zip(rows_a[0], ra, rb, strict=True)
                         if x != y and not _within(name, x, y) and not (steered and col not in HUNT_IDENTITY)]
            assert not differing, f"{table} row {i} ({ra[0]}): (column, first, second) {differing}"


def _same_code(a: Path, b: Path) -> bool:
    """Whether two reports ran the same Python sources (another engineer may be editing the kernels)."""
    sources = [json.loads((p / "manifest.json").read_text())["sources"] for p in (a, b)]
    return sources[0]["sha256"] == sources[1]["sha256"] and not any(s["changed_during_run"] for s in sources)


def _temp_files(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.tmp"))


@pytest.fixture(scope="module")
def reports_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("reports")


@pytest.fixture(scope="module")
def quick_report(reports_root) -> Path:
    # Its own process, as a user runs it: a hunt run inside this pytest process, after the other
    # hypothesis tests, was seen to explore other examples than the same hunt in a fresh process
    # (clean-clone CI run), which would make the determinism comparison below meaningless.
    run = subprocess.run(_scabench_run(reports_root, "smoke"), cwd=REPO_ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr
    assert "report.md" in run.stdout
    return reports_root / "smoke"


# ---------------------------------------------------------------------------------------------
# The report folder
# ---------------------------------------------------------------------------------------------


def test_quick_run_writes_every_part_of_the_report(quick_report):
    for name in ("report.md", "report.html", "manifest.json", *TABLES):
        assert (quick_report / name).is_file(), name
    for name in FIGURES:
        png = (quick_report / "figures" / f"{name}.png").read_bytes()
        assert png.startswith(PNG), name
    series = sorted((quick_report / "dance" / QUICK_CLIP / "exact").glob("series_*.csv.gz"))
    assert [p.name for p in series] == ["series_avoid__arms_torso.csv.gz", "series_none__arms_torso.csv.gz"]
    header = gzip.decompress(series[0].read_bytes()).split(b"\n", 1)[0].decode()
    assert header.startswith("frame,variant,q:") and "d:" in header
    assert _temp_files(quick_report) == []


def test_quick_run_tables_hold_every_section(quick_report):
    import pandas as pd

    import reference_impl as ri
    from scabench.report.plan import QUICK_BACKENDS

    accuracy = pd.read_csv(quick_report / "accuracy.csv")
    assert set(accuracy.backend) == set(QUICK_BACKENDS)
    assert {f"{a}-{b}" for a, b in ri.PAIR_KINDS} <= set(accuracy.pair)
    assert not accuracy.duplicated(["case_id", "backend"]).any()
    reference = accuracy[accuracy.backend == "reference"]
    assert (reference.status == "ok").all() and (reference.abs_error == 0).all()
    summary = pd.read_csv(quick_report / "accuracy_summary.csv")
    assert {"max_abs_error", "p99_abs_error", "sign_disagreements"} <= set(summary.columns)
    hunt = pd.read_csv(quick_report / "hunt.csv")
    assert len(hunt) and (hunt.examples > 0).all()
    dance = pd.read_csv(quick_report / "dance_metrics.csv")
    assert sorted(zip(dance["clip"], dance["collision_model"], dance["variant"], dance["scope"], strict=True)) == [
        (QUICK_CLIP, "exact", v, s) for v in ("avoid", "none") for s in ("arms_torso", "whole_body")]
    assert set(dance["theta_col_deg"]) == {2.0}
    body = dance[dance["scope"] == "whole_body"].set_index("variant")
    assert body.loc["none"].frames_in_collision > 0
    assert body.loc["avoid"].max_penetration_m < body.loc["none"].max_penetration_m
    perf = pd.read_csv(quick_report / "performance.csv")
    assert list(perf.pair) == [f"{a}-{b}" for a, b in ri.PAIR_KINDS]
    assert (perf.kernel_ns_per_pair > 0).all()


def test_report_md_has_every_section_figure_and_the_credit(quick_report):
    md = (quick_report / "report.md").read_text()
    for title in SECTIONS:
        assert f"## {title}\n" in md, title
    linked = re.findall(r"!\[[^\]]*\]\((figures/[^)]+\.png)\)", md)
    assert sorted(linked) == sorted(f"figures/{name}.png" for name in FIGURES)
    assert all((quick_report / link).is_file() for link in linked)
    assert md.count(CMU_CREDIT) >= 2  # under the title and at the end
    assert QUICK_CLIP in md


# ---------------------------------------------------------------------------------------------
# Manifest
# ---------------------------------------------------------------------------------------------


def test_manifest_schema(quick_report):
    manifest = json.loads((quick_report / "manifest.json").read_text())
    assert set(MANIFEST_KEYS) <= set(manifest)

    versions = manifest["versions"]
    assert versions["python"] == platform.python_version()
    for dist in ("numpy", "python-fcl", "coal", "trimesh", "hypothesis"):
        assert versions[dist] == metadata.version(dist), dist

    machine = manifest["machine"]
    assert isinstance(machine["cpu"], str) and machine["cpu"]
    assert machine["cores"] == os.cpu_count()

    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True).stdout.strip()
    assert manifest["git"]["commit"] == head and re.fullmatch(r"[0-9a-f]{40}", head)
    assert isinstance(manifest["git"]["dirty"], bool)
    assert re.fullmatch(r"[0-9a-f]{64}", manifest["sources"]["sha256"]) and manifest["sources"]["files"] > 10
    assert isinstance(manifest["sources"]["changed_during_run"], bool)

    assert manifest["seed"] == 0 and manifest["seeds"]["suite"] == 0
    family_seeds = manifest["seeds"]["case_families"]
    assert family_seeds and all(isinstance(v, int) for v in family_seeds.values())

    expected_files = {str(p.relative_to(REPO_ROOT)): hashlib.sha256(p.read_bytes()).hexdigest()
                      for p in default_family_paths()}
    assert {k: v["sha256"] for k, v in manifest["case_files"].items()} == expected_files
    registry = load_clip_registry()
    assert manifest["clips"] == {QUICK_CLIP: registry[QUICK_CLIP].sha256}

    command = manifest["command"]
    assert command[:2] == ["scabench", "run"] and "--quick" in command
    assert command[command.index("--name") + 1] == "smoke"
    started, finished = (dt.datetime.strptime(manifest[k], "%Y-%m-%dT%H:%M:%S%z") for k in ("started", "finished"))
    assert started <= finished
    assert manifest["skipped"] == [] and manifest["unit_failures"] == []


# ---------------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------------


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.style = ""
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.style += data


def test_html_is_self_contained(quick_report):
    page = (quick_report / "report.html").read_text()
    parser = _Tags()
    parser.feed(page)
    remote = re.compile(r"^\s*(https?:)?//", re.I)
    for tag, attrs in parser.tags:
        for attr in ("src", "href", "srcset", "poster", "data", "action"):
            value = attrs.get(attr) or ""
            assert not remote.match(value), f"<{tag} {attr}={value[:80]!r}>"
        assert tag not in ("link", "script", "iframe", "object", "embed"), f"<{tag}> in a self-contained page"
    assert not re.search(r"@import|url\(", parser.style)
    images = [attrs["src"] for tag, attrs in parser.tags if tag == "img"]
    assert len(images) == len(FIGURES)
    prefix = "data:image/png;base64,"
    for src in images:
        assert src.startswith(prefix)
        assert base64.b64decode(src[len(prefix):]).startswith(PNG)
    embedded = {base64.b64decode(src[len(prefix):]) for src in images}
    assert embedded == {(quick_report / "figures" / f"{n}.png").read_bytes() for n in FIGURES}
    assert CMU_CREDIT in page


# ---------------------------------------------------------------------------------------------
# Determinism
# ---------------------------------------------------------------------------------------------


def test_same_seed_gives_identical_tables(quick_report, reports_root):
    # The second run is a separate process too, as when a user runs the command again.
    again_run = subprocess.run(_scabench_run(reports_root, "again"), cwd=REPO_ROOT, capture_output=True, text=True)
    assert again_run.returncode == 0, again_run.stderr
    again = reports_root / "again"
    if not _same_code(quick_report, again):
        pytest.skip("the sources changed between the two runs (an edit in progress); nothing to compare")
    first_manifest, second_manifest = (json.loads((p / "manifest.json").read_text()) for p in (quick_report, again))
    for key in ("versions", "case_files", "clips", "seeds", "options"):
        assert first_manifest[key] == second_manifest[key], key
    _assert_same_tables(quick_report, again)
    for sub in ("dance", "found"):
        files = sorted(p.relative_to(quick_report) for p in (quick_report / sub).rglob("*") if p.is_file())
        assert files
        assert files == sorted(p.relative_to(again) for p in (again / sub).rglob("*") if p.is_file())
        for rel in files:
            if sub == "found" and rel.name.split("__")[0] in HISTORY_DEPENDENT:
                continue  # the hunt's minimal case of a history-dependent backend (see above)
            assert (quick_report / rel).read_bytes() == (again / rel).read_bytes(), rel


# ---------------------------------------------------------------------------------------------
# Resume after a real kill
# ---------------------------------------------------------------------------------------------


def _finished_units(report: Path) -> dict[Path, tuple[int, bytes]]:
    """Every unit with its record (a unit counts as finished once its .json is there)."""
    out = {}
    for record in (report / "units").rglob("*.json"):
        for path in (record, record.with_suffix(".csv")):
            out[path] = (path.stat().st_mtime_ns, path.read_bytes())
    return out


def test_resume_after_kill_recomputes_nothing_and_duplicates_nothing(quick_report, reports_root, tmp_path):
    report = reports_root / "killed"
    log = (tmp_path / "killed.log").open("wb")
    proc = subprocess.Popen(_scabench_run(reports_root, "killed"), cwd=REPO_ROOT, stdout=log, stderr=log,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + WAIT_FOR_UNITS_S
        while proc.poll() is None and time.monotonic() < deadline:
            if len(list((report / "units").rglob("*.json"))) >= 6:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be killed:\n" + (tmp_path / "killed.log").read_text()
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its worker processes, as an OOM kill would
    finally:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL
    assert not (report / "report.md").exists()

    finished = _finished_units(report)
    all_units = len(list((quick_report / "units").rglob("*.json")))
    assert 6 <= len(finished) // 2 < all_units
    stale = report / "units" / "accuracy" / ".left-by-a-kill.csv.0a1b2c.tmp"
    stale.write_text("partial")

    resumed = subprocess.run(_scabench_run(reports_root, "killed", "--resume"), cwd=REPO_ROOT, capture_output=True,
                             text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert "Traceback" not in resumed.stderr

    for path, (mtime, data) in finished.items():  # nothing finished was recomputed or rewritten
        assert path.stat().st_mtime_ns == mtime, path
        assert path.read_bytes() == data, path
    assert len(list((report / "units").rglob("*.json"))) == all_units
    assert _temp_files(report) == []

    import pandas as pd

    rows_per_kind = {}
    for record in (report / "units").rglob("*.json"):
        info = json.loads(record.read_text())
        rows_per_kind[info["kind"]] = rows_per_kind.get(info["kind"], 0) + info["rows"]
    accuracy = pd.read_csv(report / "accuracy.csv")
    assert len(accuracy) == rows_per_kind["accuracy"]
    assert not accuracy.duplicated(["case_id", "backend"]).any()
    dance = pd.read_csv(report / "dance_metrics.csv")
    assert len(dance) == rows_per_kind["dance"] and not dance.duplicated(["clip", "collision_model", "variant", "scope", "theta_col_deg"]).any()
    hunt = pd.read_csv(report / "hunt.csv")
    assert len(hunt) == rows_per_kind["hunt"] and not hunt.duplicated(["backend", "pair"]).any()
    if _same_code(quick_report, report):
        _assert_same_tables(quick_report, report)  # interrupted and resumed = run in one go


# ---------------------------------------------------------------------------------------------
# Never overwrite another report; missing data
# ---------------------------------------------------------------------------------------------


def test_existing_report_is_not_overwritten_without_force(tmp_path):
    existing = tmp_path / "mine"
    existing.mkdir()
    (existing / "report.md").write_text("precious")
    code, _, err = run_cli(quick_run_args(tmp_path, "mine"))
    assert code == 2
    assert "--force" in err and "--resume" in err and "Traceback" not in err
    assert (existing / "report.md").read_text() == "precious"
    assert sorted(p.name for p in existing.iterdir()) == ["report.md"]


def test_force_does_not_delete_a_folder_that_is_not_a_report(tmp_path):
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me")
    code, _, err = run_cli(quick_run_args(tmp_path, "notes", "--force"))
    assert code == 2 and "not a scabench report" in err
    assert (folder / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("name", ["../elsewhere", "a/b", "..", ""])
def test_report_name_must_be_a_plain_folder_name(tmp_path, name):
    code, _, err = run_cli(quick_run_args(tmp_path / "reports", name))
    assert code == 2 and "--name" in err
    assert not (tmp_path / "elsewhere").exists() and not (tmp_path / "reports").exists()


@pytest.fixture(scope="module")
def report_without_data(tmp_path_factory):
    """A forced quick run over an old report, with no clip anywhere and coal 'not installed'."""
    import scabench.backends
    import scabench.motion.data
    import scabench.perf.timing
    import scabench.report.plan
    from scabench.backends import BackendUnavailable

    root = tmp_path_factory.mktemp("nodata")
    old = root / "nodata"
    (old / "units").mkdir(parents=True)
    (old / "report.md").write_text("an old report")
    (old / "old-marker.txt").write_text("from the old report")
    real_get_backend = scabench.backends.get_backend

    def get_backend(name, *args, **kwargs):
        if name.startswith("coal"):
            raise BackendUnavailable(name, "coal is not installed (simulated by the test)")
        return real_get_backend(name, *args, **kwargs)

    def no_download(*args, **kwargs):
        raise OSError("network disabled by the test")

    empty = tmp_path_factory.mktemp("empty-data")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SCABENCH_DATA", str(empty))
        mp.setattr(scabench.motion.data, "cache_dir", lambda: empty / "cache")
        mp.setattr(scabench.motion.data, "_download", no_download)
        for module in (scabench.backends, scabench.report.plan, scabench.perf.timing):  # each binds the name
            mp.setattr(module, "get_backend", get_backend)
        code, out, err = run_cli(quick_run_args(root, "nodata", "--force"))
    return old, code, out, err


def test_force_replaces_an_existing_report(report_without_data):
    report, code, _, err = report_without_data
    assert code == 0, err
    assert not (report / "old-marker.txt").exists()
    assert (report / "report.md").read_text() != "an old report"


def test_missing_clips_and_backend_are_reported_not_raised(report_without_data):
    import pandas as pd

    report, code, _, err = report_without_data
    assert code == 0, err
    assert "Traceback" not in err
    assert f"skipped dance {QUICK_CLIP}" in err and "not found" in err
    assert "no clip found" in err
    assert "skipped accuracy coal" in err

    manifest = json.loads((report / "manifest.json").read_text())
    assert manifest["clips"] == {}
    skipped = {(s["section"], s["what"]): s["why"] for s in manifest["skipped"]}
    assert "network disabled by the test" in skipped[("dance", QUICK_CLIP)]
    assert "simulated by the test" in skipped[("accuracy", "coal")]
    assert manifest["unit_failures"] == []

    md = (report / "report.md").read_text()
    skipped_section = md.split("## Skipped", 1)[1]
    assert QUICK_CLIP in skipped_section and "coal" in skipped_section
    dance_section = md.split("## Dance case study", 1)[1].split("## ", 1)[0]
    assert "no clip was found" in dance_section and "_no rows_" in dance_section
    assert not (report / "figures" / "fig3_arm_torso.png").exists()
    assert (report / "figures" / "fig1_humanoid.png").exists()
    accuracy = pd.read_csv(report / "accuracy.csv")
    assert len(accuracy) and not accuracy.backend.str.startswith("coal").any()
    perf = pd.read_csv(report / "performance.csv")
    assert (perf.kernel_ns_per_pair > 0).all() and perf.coal_ns_per_pair.isna().all()
    assert CMU_CREDIT in md
