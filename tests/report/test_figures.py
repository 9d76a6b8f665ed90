"""scabench.report.figures: every figure function returns PNG bytes, also for empty inputs."""

import numpy as np
import pandas as pd
import pytest

from scabench.motion.humanoid import load_humanoid
from scabench.report import figures

PNG = b"\x89PNG"


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def _accuracy_rows():
    rng = np.random.default_rng(1)
    rows = []
    for pair in ("sphere-sphere", "capsule-capsule", "capsule-ellipsoid"):
        for backend in ("reference", "paper", "fcl"):
            for i in range(8):
                rows.append({"pair": pair, "backend": backend, "status": "ok" if i else "unsupported",
                             "abs_error": 0.0 if backend == "reference" else 10 ** rng.uniform(-12, -3),
                             "time_s": 10 ** rng.uniform(-6, -4)})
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
    assert figures.distance_over_time_figure(t, series, band=2.0, title="Fig. 3").startswith(PNG)
    names = ["left_shoulder_abduction", "left_elbow"]
    angles = {"avoid": np.c_[10 * t, 20 * t], "avoid+join": np.c_[5 * t, 15 * t]}
    assert figures.joint_angles_figure(t, angles, names, title="Fig. 5").startswith(PNG)


def test_table_figures():
    rows = _accuracy_rows()
    assert figures.error_distribution_figure(rows).startswith(PNG)
    assert figures.time_per_query_figure(rows).startswith(PNG)


def test_empty_inputs(model):
    empty = pd.DataFrame(columns=["pair", "backend", "status", "abs_error", "time_s"])
    assert figures.error_distribution_figure(empty).startswith(PNG)
    assert figures.time_per_query_figure(empty).startswith(PNG)
    assert figures.distance_over_time_figure([], {}).startswith(PNG)
    assert figures.joint_angles_figure([], {}, []).startswith(PNG)
    assert figures.humanoid_figure(model, np.zeros(0)).startswith(PNG)


def test_data_uri_and_colours():
    uri = figures.to_data_uri(b"\x89PNGxyz")
    assert uri.startswith("data:image/png;base64,")
    assert figures.color_for("some-new-label") == figures.color_for("some-new-label")
