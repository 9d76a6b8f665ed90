"""scabench.report.figures: every figure function returns PNG bytes with the SVG beside them, also for empty inputs."""

import numpy as np
import pandas as pd
import pytest

from scabench.motion.humanoid import load_humanoid
from scabench.report import figures

PNG = b"\x89PNG"


def both(fig) -> bool:
    """A figure in both formats: PNG bytes and an SVG document."""
    return isinstance(fig, figures.Rendered) and fig.startswith(PNG) and b"<svg" in fig.svg[:2000] \
        and fig.as_format("png") == bytes(fig)


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def _accuracy_rows():
    rng = np.random.default_rng(1)
    rows = []
    for pair in ("sphere-sphere", "capsule-capsule", "capsule-ellipsoid"):
        for backend in ("reference", "paper", "fcl"):
            for i in range(8):
                level = "medium" if backend == "fcl" else None
                rows.append({"pair": pair, "backend": backend if level is None else f"fcl-hull@{level}",
                             "status": "ok" if i else "unsupported",
                             "abs_error": 0.0 if backend == "reference" or i == 1 else 10 ** rng.uniform(-12, -3),
                             "time_s": 10 ** rng.uniform(-6, -4), "tessellation": level,
                             "hausdorff_a": 1e-3 if level else np.nan, "hausdorff_b": 2e-3 if level else np.nan})
    return pd.DataFrame(rows)


def test_humanoid_figures(model):
    q = np.zeros(model.n_dof)
    assert figures.humanoid_figure(model, q).startswith(PNG)
    q2 = q.copy()
    q2[model.dof_names.index("left_shoulder_abduction")] = 0.5
    assert figures.posture_pair_figure(model, q, q2, "Fig. 4").startswith(PNG)


def test_time_series_figures():
    t = np.linspace(0, 2, 50)
    series = {"no avoidance": 3 * np.sin(t), "avoid": 1 + np.sin(t) ** 2, "iterate+smooth_join": 2 + 0 * t}
    assert figures.distance_over_time_figure(t, series, band=20.0, title="Fig. 3").startswith(PNG)
    names = ["left_shoulder_abduction", "left_elbow"]
    angles = {"avoid": np.c_[10 * t, 20 * t], "avoid+join": np.c_[5 * t, 15 * t]}
    assert figures.joint_angles_figure(t, angles, names, title="Fig. 5").startswith(PNG)


def test_table_figures():
    rows = _accuracy_rows()
    assert both(figures.error_distribution_figure(rows))
    assert both(figures.error_vs_resolution_figure(rows))
    perf = pd.DataFrame({"pair": ["sphere-sphere", "capsule-capsule"], "kernel_ns_per_pair": [10.0, 20.0],
                         "paper_ns_per_pair": [30.0, None], "coal_ns_per_pair": [1000.0, 900.0],
                         "fcl_ns_per_call": [20000.0, None]})
    assert both(figures.performance_figure(perf))
    history = pd.DataFrame({"order": [0, 0, 1], "commit": ["aaaaaaa", "aaaaaaa", "bbbbbbb"],
                            "date": ["2026-01-01", "2026-01-01", "2026-01-02"], "suite": ["full", "full", "quick"],
                            "benchmark": ["test_a[x]", "test_b", "test_a[x]"], "ratio": [0.5, 2.0, 0.4]})
    assert both(figures.history_figure(history))


def test_svg_is_reproducible():
    rows = _accuracy_rows()
    assert figures.error_vs_resolution_figure(rows).svg == figures.error_vs_resolution_figure(rows).svg


def test_empty_inputs(model):
    empty = pd.DataFrame(columns=["pair", "backend", "status", "abs_error", "time_s"])
    assert both(figures.error_distribution_figure(empty))
    assert both(figures.error_vs_resolution_figure(empty))
    assert both(figures.performance_figure(pd.DataFrame()))
    assert both(figures.history_figure(pd.DataFrame()))
    assert figures.distance_over_time_figure([], {}).startswith(PNG)
    assert figures.joint_angles_figure([], {}, []).startswith(PNG)
    assert figures.humanoid_figure(model, np.zeros(0)).startswith(PNG)


def test_data_uri_and_colours():
    uri = figures.to_data_uri(b"\x89PNGxyz")
    assert uri.startswith("data:image/png;base64,")
    assert figures.color_for("some-new-label") == figures.color_for("some-new-label")
