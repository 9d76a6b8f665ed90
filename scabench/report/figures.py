"""Figures for the report: the humanoid's collision volumes, distance and joint-angle traces,
accuracy, error against tessellation resolution, performance and its history.

Every function returns a :class:`Rendered`: the PNG bytes, with the same figure as SVG in its ``svg``
attribute (matplotlib, Agg backend, no display). Geometry comes only from
:func:`scabench.motion.humanoid.volumes.volume_poses`; this module only draws outlines of the volumes it is
given. Empty inputs give a panel saying "no data" rather than an error.

Colours are consistent across figures: known labels (the paper's methods) and the built-in backends
have fixed colours; any other label gets the next free colour in order of first appearance within
the process.
"""

from __future__ import annotations

import base64
import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = [
    "humanoid_figure",
    "posture_pair_figure",
    "distance_over_time_figure",
    "joint_angles_figure",
    "theta_sweep_figure",
    "error_distribution_figure",
    "error_vs_resolution_figure",
    "performance_figure",
    "history_figure",
    "Rendered",
    "FORMATS",
    "to_data_uri",
    "color_for",
]

DPI = 110
FIGSIZE = (8, 4.5)
#: The file formats of every figure (the value of a :class:`Rendered` is the first).
FORMATS = ("png", "svg")


class Rendered(bytes):
    """A figure as PNG bytes, with the same figure as SVG text in :attr:`svg`.

    Attributes
    ----------
    svg : bytes
        The SVG rendering (no timestamp, so the same figure gives the same bytes).
    """

    def __new__(cls, png: bytes, svg: bytes):
        obj = super().__new__(cls, png)
        obj.svg = svg
        return obj

    def as_format(self, fmt: str) -> bytes:
        """The bytes of the figure in ``fmt`` (one of :data:`FORMATS`)."""
        if fmt == "png":
            return bytes(self)
        if fmt == "svg":
            return self.svg
        raise ValueError(f"fmt: expected one of {FORMATS}, got {fmt!r}")

_PALETTE = list(plt.get_cmap("tab20").colors)
_FIXED = {
    # the paper's methods (Figs. 3, 5, 6)
    "no avoidance": "#7f7f7f",
    "avoid": "#d62728",
    "avoid+join": "#1f77b4",
    "avoid+join_each_dof": "#17becf",
    "avoid+join_band": "#9467bd",
    "accumulate": "#ff7f0e",
    "accumulate+join": "#8c564b",
    "iterate+smooth_join": "#2ca02c",
    "none": "#7f7f7f",
    # built-in backends
    "reference": "#000000",
    "paper": "#2ca02c",
    "fcl": "#1f77b4",
    "fcl-unsigned": "#aec7e8",
    "fcl-mesh": "#17becf",
    "fcl-hull": "#9edae5",
    "coal": "#ff7f0e",
    "coal-mesh": "#ffbb78",
    "coal-hull": "#8c564b",
    "mujoco": "#9467bd",
    "mujoco-hull": "#c5b0d5",
    "pybullet": "#d62728",
    "pybullet-hull": "#ff9896",
    "drake": "#e377c2",
    "drake-hull": "#f7b6d2",
    "distance3d-gjk": "#bcbd22",
    "distance3d-gjk-epa": "#dbdb8d",
    "distance3d-gjk-mpr": "#7f7f00",
    "distance3d-hull": "#c49c94",
}
_ASSIGNED: dict[str, object] = {}

# Colours of the volume kinds in the humanoid wireframe.
_KIND_COLOR = {
    "sphere": "#9467bd",
    "capsule": "#1f77b4",
    "ellipsoid": "#ff7f0e",
    "elliptical_capsule": "#2ca02c",
}


def color_for(label: str):
    """A colour for ``label``, the same for every figure drawn in this process."""
    label = str(label)
    if label.split("@")[0] in _FIXED:  # a tessellated backend's level keeps its library's colour
        return _FIXED[label.split("@")[0]]
    if label not in _ASSIGNED:
        used = set(_FIXED.values()) | {matplotlib.colors.to_hex(c) for c in _ASSIGNED.values()}
        free = [c for c in _PALETTE if matplotlib.colors.to_hex(c) not in used]
        _ASSIGNED[label] = free[0] if free else _PALETTE[len(_ASSIGNED) % len(_PALETTE)]
    return _ASSIGNED[label]


def to_data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` for embedding a PNG in HTML."""
    return "data:image/png;base64," + base64.b64encode(bytes(png)).decode("ascii")


# ----------------------------------------------------------------------------- helpers

def _new_figure(figsize=FIGSIZE) -> Figure:
    # Figure() directly (not pyplot) so nothing is kept in pyplot's global state.
    return Figure(figsize=figsize, dpi=DPI)


def _png(fig: Figure) -> Rendered:
    out = {}
    for fmt in FORMATS:
        buf = io.BytesIO()
        # a fixed salt for the SVG's element ids (random by default), no date: the same figure, the same bytes
        with matplotlib.rc_context({"svg.hashsalt": "scabench"}):
            fig.savefig(buf, format=fmt, dpi=DPI, bbox_inches="tight",
                        metadata={"Date": None} if fmt == "svg" else None)
        out[fmt] = buf.getvalue()
    return Rendered(out["png"], out["svg"])


def _no_data(ax, text="no data"):
    put = ax.text2D if getattr(ax, "name", "") == "3d" else ax.text
    put(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=12, color="0.4")
    if getattr(ax, "name", "") != "3d":
        ax.set_xticks([])
        ax.set_yticks([])


def _empty_figure(title: str = "", text: str = "no data") -> bytes:
    fig = _new_figure()
    ax = fig.add_subplot(1, 1, 1)
    _no_data(ax, text)
    if title:
        ax.set_title(title)
    return _png(fig)


# ----------------------------------------------------------------------------- humanoid wireframe

_N_CIRCLE = 40


def _ring(center, u, v, ru, rv, n=_N_CIRCLE):
    """Points of the ellipse center + ru cos(t) u + rv sin(t) v, shape (n+1, 3)."""
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return center[None, :] + np.cos(t)[:, None] * ru * u[None, :] + np.sin(t)[:, None] * rv * v[None, :]


def _arc(center, u, w, ru, rw, n=_N_CIRCLE // 2):
    """Half ellipse center + ru cos(t) u + rw sin(t) w for t in [0, pi] (a cap outline)."""
    t = np.linspace(0.0, np.pi, n + 1)
    return center[None, :] + np.cos(t)[:, None] * ru * u[None, :] + np.sin(t)[:, None] * rw * w[None, :]


def _volume_curves(kind, c, R, semi, half, radius, a=None, b=None):
    """Polylines (each an (n, 3) array) outlining one volume."""
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    curves = []
    if kind == "sphere":
        r = float(radius) if np.isfinite(radius) else float(semi[0])
        curves += [_ring(c, x, y, r, r), _ring(c, x, z, r, r), _ring(c, y, z, r, r)]
    elif kind == "ellipsoid":
        sa, sb, sc = (float(s) for s in semi)
        curves += [_ring(c, x, y, sa, sb), _ring(c, x, z, sa, sc), _ring(c, y, z, sb, sc)]
    elif kind == "capsule":
        r = float(radius)
        a = c - half * z if a is None else a
        b = c + half * z if b is None else b
        curves.append(np.stack([a, b]))
        for s in np.linspace(-1.0, 1.0, 3):
            curves.append(_ring(c + s * half * z, x, y, r, r))
        # side silhouettes and the hemispherical caps
        for u in (x, y):
            curves.append(np.stack([a + r * u, b + r * u]))
            curves.append(np.stack([a - r * u, b - r * u]))
            curves.append(_arc(b, u, z, r, r))
            curves.append(_arc(a, u, -z, r, r))
    elif kind == "elliptical_capsule":
        sa, sb, sc = (float(s) for s in semi)
        for s in np.linspace(-1.0, 1.0, 4 if half > 0 else 1):
            curves.append(_ring(c + s * half * z, x, y, sa, sb))
        top, bot = c + half * z, c - half * z
        curves.append(_ring(top + 0.6 * sc * z, x, y, 0.8 * sa, 0.8 * sb))
        curves.append(_ring(bot - 0.6 * sc * z, x, y, 0.8 * sa, 0.8 * sb))
        for u, ru in ((x, sa), (y, sb)):
            curves.append(np.stack([bot + ru * u, top + ru * u]))
            curves.append(np.stack([bot - ru * u, top - ru * u]))
            curves.append(_arc(top, u, z, ru, sc))
            curves.append(_arc(bot, u, -z, ru, sc))
    else:  # unknown kind: mark its centre
        curves.append(c[None, :])
    return curves


def _set_cube_limits(ax, lo, hi):
    mid, span = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) * 1.05
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(mid[2] - span, mid[2] + span)


def _draw_humanoid(ax, model, q, title=""):
    """Draw the wireframe of ``model``'s volumes in posture ``q`` on a 3-D axes.

    Returns the (lo, hi) corners of the drawn points' bounding box, or None.
    """
    from scabench.motion.humanoid.volumes import volume_poses

    q = np.asarray(q, dtype=float).reshape(-1)
    poses = volume_poses(model, q)
    a_all, b_all = poses.a, poses.b
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    pts = []
    segs, colors, widths = [], [], []
    for i, kind in enumerate(poses.kinds):
        curves = _volume_curves(kind, poses.center[i], poses.rotation[i], poses.semi_axes[i],
                                float(poses.half_length[i]), float(poses.radius[i]),
                                a_all[i], b_all[i])
        color = _KIND_COLOR.get(kind, "0.3")
        for k, cv in enumerate(curves):
            pts.append(cv)
            if len(cv) < 2:
                ax.scatter(cv[:, 0], cv[:, 1], cv[:, 2], color=color, s=6)
                continue
            segs.append(cv)
            colors.append(color)
            widths.append(1.6 if (kind == "capsule" and k == 0) else 0.8)
    if segs:  # one collection: far faster than one Line3D per curve
        ax.add_collection3d(Line3DCollection(segs, colors=colors, linewidths=widths))
    box = None
    if pts:
        allp = np.concatenate(pts)
        box = (allp.min(axis=0), allp.max(axis=0))
        _set_cube_limits(ax, *box)
    try:
        ax.set_box_aspect((1, 1, 1))
    except Exception:  # pragma: no cover - very old matplotlib
        pass
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.tick_params(labelsize=7)
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    if title:
        ax.set_title(title)
    return box


def _kind_legend(fig):
    from matplotlib.lines import Line2D

    handles = [Line2D([0], [0], color=c, lw=1.5, label=k.replace("_", " ")) for k, c in _KIND_COLOR.items()]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)


def humanoid_figure(model, q, title: str = "Humanoid collision volumes") -> bytes:
    """The humanoid in posture ``q`` as a 3-D wireframe of its collision volumes (paper Fig. 1)."""
    fig = _new_figure()
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    if model is None or q is None or np.size(q) == 0:
        _no_data(ax)
        ax.set_title(title)
        return _png(fig)
    _draw_humanoid(ax, model, q, title=title)
    ax.view_init(elev=15, azim=30)
    _kind_legend(fig)
    return _png(fig)


def posture_pair_figure(model, q_without, q_with, title: str = "") -> bytes:
    """Two postures side by side, front view (paper Fig. 4a without / 4b with avoidance)."""
    fig = _new_figure()
    drawn, boxes = [], []
    for k, (q, sub) in enumerate(((q_without, "(a) without avoidance"), (q_with, "(b) with avoidance"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        if model is None or q is None or np.size(q) == 0:
            _no_data(ax)
            ax.set_title(sub)
            continue
        box = _draw_humanoid(ax, model, q, title=sub)
        ax.view_init(elev=5, azim=0)  # looking along -x at the humanoid's front (x forward, z up)
        ax.set_xticklabels([])  # depth axis: edge-on in the front view
        ax.set_xlabel("")
        drawn.append(ax)
        if box is not None:
            boxes.append(box)
    if boxes:  # same scale in both panels
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        for ax in drawn:
            _set_cube_limits(ax, lo, hi)
    if title:
        fig.suptitle(title)
    _kind_legend(fig)
    return _png(fig)


# ----------------------------------------------------------------------------- time series

def distance_over_time_figure(t, series: dict, threshold: float = 0.0, band=None, title: str = "") -> bytes:
    """Minimum distance (mm) over time, one line per label (paper Fig. 3).

    Parameters
    ----------
    t : array, shape (T,)
        Time [s].
    series : dict label -> array (T,)
        Minimum distance in mm.
    threshold : float
        Drawn as a dashed horizontal line (mm), 0 = contact.
    band : float or (lo, hi), optional
        Shaded joining band in mm, e.g. ``20.0`` for d_t = 2 cm (shades 0..20).
    """
    fig = _new_figure()
    ax = fig.add_subplot(1, 1, 1)
    t = np.asarray(t if t is not None else [], dtype=float).reshape(-1)
    drawn = False
    for label, y in (series or {}).items():
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.size == 0:
            continue
        tt = t if t.size == y.size else np.arange(y.size, dtype=float)
        ax.plot(tt, y, color=color_for(label), lw=1.3, label=str(label))
        drawn = True
    if not drawn:
        _no_data(ax)
        if title:
            ax.set_title(title)
        return _png(fig)
    if band is not None:
        lo, hi = (0.0, float(band)) if np.isscalar(band) else (float(band[0]), float(band[1]))
        ax.axhspan(lo, hi, color="0.85", alpha=0.6, zorder=0, label=f"joining band ({lo:g}–{hi:g} mm)")
    ax.axhline(float(threshold), color="k", ls="--", lw=1.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("minimum distance [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return _png(fig)


def joint_angles_figure(t, angles: dict, names: list, title: str = "") -> bytes:
    """Joint angles (degrees) over time, one stacked subplot per joint (paper Figs. 5-6).

    Parameters
    ----------
    t : array, shape (T,)
    angles : dict label -> array (T, len(names)) in degrees (a 1-D array for a single joint)
    names : list of joint names, one subplot each
    """
    names = list(names or [])
    t = np.asarray(t if t is not None else [], dtype=float).reshape(-1)
    data = {}
    for label, a in (angles or {}).items():
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.size:
            data[label] = a
    if not names or not data:
        return _empty_figure(title)
    n = len(names)
    fig = _new_figure(figsize=(FIGSIZE[0], max(FIGSIZE[1], 1.6 * n)))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, (ax, name) in enumerate(zip(axes, names, strict=True)):
        for label, a in data.items():
            if j >= a.shape[1]:
                continue
            y = a[:, j]
            tt = t if t.size == y.size else np.arange(y.size, dtype=float)
            ax.plot(tt, y, color=color_for(label), lw=1.2, label=str(label))
        ax.set_ylabel(f"{name}\n[deg]", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return _png(fig)


def theta_sweep_figure(rows) -> bytes:
    """Frames in collision and correction steps over 1 deg/frame against theta_col, per reading.

    Parameters
    ----------
    rows : DataFrame
        Dance metrics with columns variant, collision_model, theta_col_deg, frames_in_collision,
        correction_steps_over_1deg (summed over the clips here); one panel column per collision model.
    """
    if rows is None or not len(rows):
        return _empty_figure("theta_col sweep")
    models = sorted(rows["collision_model"].unique())
    fig = _new_figure(figsize=(FIGSIZE[0], 6.0))
    axes = fig.subplots(2, len(models), sharex=True, sharey="row", squeeze=False)
    metrics = (("frames_in_collision", "frames in collision"), ("correction_steps_over_1deg", "correction steps\n> 1 deg/frame"))
    for c, model in enumerate(models):
        g = rows[rows["collision_model"] == model]
        for r, (col, label) in enumerate(metrics):
            ax = axes[r, c]
            for variant, v in g.groupby("variant", sort=False):
                if variant == "none" and col != "frames_in_collision":
                    continue
                per_theta = v.groupby("theta_col_deg")[col].sum()
                if variant == "none" or len(per_theta) == 1:
                    ax.axhline(float(per_theta.iloc[0]), color=color_for(variant), ls=":", lw=1.0, label=variant)
                    continue
                ax.plot(per_theta.index, per_theta.to_numpy(), marker="o", ms=3, lw=1.2, color=color_for(variant),
                        label=variant)
            if c == 0:  # the rows share their y axis
                ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=8)
            if r == 0:
                ax.set_title(f"{model} collision model", fontsize=9)
            if r == 1:
                ax.set_xlabel("theta_col [deg]")
    axes[0, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    fig.suptitle("theta_col sensitivity, arms-torso scope, all clips")
    fig.tight_layout()
    return _png(fig)


# ----------------------------------------------------------------------------- accuracy

#: Absolute errors (m) at or below this are drawn on the reference's zero line and counted as exact
#: (a few units in the last place of a metre-scale double).
EXACT_M = 1e-12


def _grid(n, max_cols=5):
    cols = min(max_cols, max(1, n))
    rows = int(np.ceil(n / cols))
    return rows, cols


def _base(name: str) -> str:
    return str(name).split("@")[0]


def _backend_order(name: str):
    from scabench.backends.tessellation import LEVEL_ORDER

    order = list(_FIXED)
    base, _, level = str(name).partition("@")
    return (order.index(base) if base in order else len(order), base,
            LEVEL_ORDER.index(level) if level in LEVEL_ORDER else -1, name)


def error_distribution_figure(rows, reference: str = "reference") -> Rendered:
    """|error| (mm, log scale) against the exact reference per backend, one panel per pair type.

    The reference is the black line at the bottom of each panel: answers within :data:`EXACT_M` of
    it (exact up to the rounding of a double; a log axis has no zero) sit on that line as crosses.
    Only answered cases (``status == "ok"``) are drawn; the reference's own rows are left out.

    Parameters
    ----------
    rows : DataFrame
        ``accuracy.csv`` rows: ``pair``, ``backend``, ``status``, ``abs_error`` (m).
    reference : str
        The backend the errors are measured against.
    """
    title = "Distance error against the exact reference"
    need = {"pair", "backend", "status", "abs_error"}
    if rows is None or len(rows) == 0 or not need.issubset(rows.columns):
        return _empty_figure(title)
    ok = rows[(rows["status"] == "ok") & (rows["backend"].astype(str) != reference)]
    ok = ok[np.isfinite(ok["abs_error"].astype(float))]
    if ok.empty:
        return _empty_figure(title)
    pairs = sorted(ok["pair"].astype(str).unique())
    backends = sorted(ok["backend"].astype(str).unique(), key=_backend_order)
    nr, nc = _grid(len(pairs))
    fig = _new_figure(figsize=(2.5 * nc + 1.0, 3.1 * nr + 1.6))
    axes = fig.subplots(nr, nc, sharey=True, sharex=True, squeeze=False)
    rng = np.random.default_rng(0)
    exact_mm = 1e3 * EXACT_M
    floor = exact_mm / 10  # where the exact answers are drawn, below every inexact one
    top = max(1e3 * float(ok["abs_error"].astype(float).max()), 10 * exact_mm)
    for k, ax in enumerate(axes.flat):
        if k >= len(pairs):
            ax.set_visible(False)
            continue
        pair = pairs[k]
        g = ok[ok["pair"].astype(str) == pair]
        ax.axhline(floor, color="k", lw=1.2, zorder=1)
        for i, be in enumerate(backends):
            err = 1e3 * g.loc[g["backend"].astype(str) == be, "abs_error"].astype(float).to_numpy()
            if not err.size:
                continue
            c = color_for(_base(be))
            exact = err <= exact_mm
            jitter = rng.uniform(-0.25, 0.25, err.size)
            ax.scatter(i + jitter[~exact], err[~exact], s=6, color=c, alpha=0.55, lw=0, zorder=3)
            if exact.any():
                ax.scatter(i + jitter[exact], np.full(exact.sum(), floor), s=14, marker="x", color=c, lw=0.8,
                           zorder=3)
            ax.plot([i - 0.35, i + 0.35], [max(err.max(), floor)] * 2, color=c, lw=1.5, zorder=4)
        ax.set_yscale("log")
        ax.set_ylim(floor / 4, top * 4)
        ax.set_title(pair.replace("elliptical_capsule", "ell. capsule"), fontsize=8.5, pad=3)
        ax.grid(axis="y", alpha=0.3)
        ax.tick_params(axis="y", labelsize=7)
    decades = [10.0 ** e for e in range(int(np.ceil(np.log10(exact_mm))) + 1, int(np.log10(top * 4)) + 1, 2)]
    axes[0, 0].set_yticks([floor, *decades])
    axes[0, 0].set_yticklabels(["exact", *[f"1e{int(np.log10(d))}" for d in decades]])
    axes[0, 0].minorticks_off()
    for ax in axes.flat:
        ax.minorticks_off()
    for ax in axes[-1]:
        if ax.get_visible():
            ax.set_xticks(range(len(backends)))
            ax.set_xticklabels(backends, rotation=90, fontsize=6.5)
    for k in range(len(pairs), nr * nc):  # a hidden panel's column: label the visible one above it
        r, c = divmod(k, nc)
        if r > 0:
            axes[r - 1, c].tick_params(axis="x", labelbottom=True)
            axes[r - 1, c].set_xticks(range(len(backends)))
            axes[r - 1, c].set_xticklabels(backends, rotation=90, fontsize=6.5)
    axes[0, 0].set_xlim(-0.6, len(backends) - 0.4)
    for r in range(nr):
        axes[r, 0].set_ylabel("|error| [mm]", fontsize=8)
    from matplotlib.lines import Line2D

    handles = [Line2D([0], [0], color="k", lw=1.2, label="reference (error 0)"),
               Line2D([0], [0], marker="x", ls="", color="0.3", label=f"exact (|error| <= {EXACT_M:g} m)"),
               Line2D([0], [0], marker="o", ls="", ms=3, color="0.3", label="one case"),
               Line2D([0], [0], color="0.3", lw=1.5, label="worst case")]
    fig.legend(handles=handles, loc="upper center", ncol=4, fontsize=8, frameon=False, bbox_to_anchor=(0.5, 1.0))
    fig.suptitle(title, y=1.04)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _png(fig)


def _pair_vertices(pair: str, level: str) -> float:
    """Mean vertices per shape of a pair type's two tessellations at ``level``."""
    from scabench.report.legend import level_vertices

    closed, swept = level_vertices(level)
    kinds = str(pair).split("-")
    return float(np.mean([swept if "capsule" in k else closed for k in kinds]))


def error_vs_resolution_figure(rows) -> Rendered:
    """Worst and median |error| (mm) against the vertices of the tessellation (log-log), per library,
    one panel for the BVH meshes and one for the convex hulls, with the tessellations' Hausdorff bound.

    Parameters
    ----------
    rows : DataFrame
        ``accuracy.csv`` rows with ``backend``, ``pair``, ``status``, ``abs_error`` (m), ``tessellation``
        (the level, empty for exact primitives), ``hausdorff_a``, ``hausdorff_b`` (m). A backend whose
        name (before ``@``) holds ``hull`` is a hull, any other tessellated backend a mesh.

    Notes
    -----
    The bound ``|sd(P_A, P_B) - sd(K_A, K_B)| <= H_A + H_B`` holds case by case; drawn are its median
    and its 99th percentile over the cases of a level (a few very large special cases have a bound of
    metres). The x position of a level is the median over its cases of the pair's mean vertices per shape.
    """
    title = "Error against tessellation resolution"
    need = {"backend", "pair", "status", "abs_error", "tessellation", "hausdorff_a", "hausdorff_b"}
    if rows is None or not len(rows) or not need.issubset(rows.columns):
        return _empty_figure(title)
    t = rows[rows["tessellation"].notna() & (rows["tessellation"].astype(str) != "")].copy()
    if t.empty:
        return _empty_figure(title, "no tessellated backend in this run")
    t["library"] = t["backend"].astype(str).map(_base)
    t["level"] = t["tessellation"].astype(str)
    t["vertices"] = [_pair_vertices(p, lv) for p, lv in zip(t["pair"], t["level"], strict=True)]
    t["bound_mm"] = 1e3 * (t["hausdorff_a"].astype(float) + t["hausdorff_b"].astype(float))
    t["err_mm"] = 1e3 * t["abs_error"].astype(float)
    kinds = (("mesh", "BVH triangle mesh"), ("hull", "convex hull (GJK/EPA)"))
    fig = _new_figure(figsize=(10.5, 6.4))
    axes = fig.subplots(1, 2, sharey=True, squeeze=False)[0]
    for ax, (kind, label) in zip(axes, kinds, strict=True):
        sub = t[t["library"].str.contains("hull") == (kind == "hull")]
        if sub.empty:
            _no_data(ax, f"no {kind} backend in this run")
            ax.set_title(label, fontsize=10)
            continue
        levels = sub.groupby("level")["vertices"].median().sort_values()
        bounds = sub.groupby("level")["bound_mm"]
        ax.plot(levels.to_numpy(), bounds.quantile(0.99).reindex(levels.index).to_numpy(), color="0.45", lw=2.5,
                alpha=0.5, marker="_", ms=22, mew=2.5, label="Hausdorff bound, 99th pct")
        ax.plot(levels.to_numpy(), bounds.median().reindex(levels.index).to_numpy(), color="0.45", lw=2.5, ls=":",
                alpha=0.7, marker="_", ms=22, mew=2.5, label="Hausdorff bound, median")
        for lv, x in levels.items():
            ax.annotate(lv, (x, 1.0), xycoords=("data", "axes fraction"), xytext=(0, -12),
                        textcoords="offset points", ha="center", fontsize=7, color="0.35")
        for n_lib, (lib, g) in enumerate(sub.groupby("library", sort=True)):
            size = max(3.0, 9.0 - 3.0 * n_lib)  # equal values of two libraries stay visible, one inside the other
            ans = g[g["status"] == "ok"]
            if ans.empty:
                continue
            x = ans.groupby("level")["vertices"].median()
            worst = ans.groupby("level")["err_mm"].max().reindex(x.index)
            med = ans.groupby("level")["err_mm"].median().reindex(x.index)
            order = np.argsort(x.to_numpy())
            c = color_for(lib)
            ax.plot(x.to_numpy()[order], worst.to_numpy()[order], marker="o", ms=size, color=c, lw=1.5,
                    label=f"{lib}, worst")
            ax.plot(x.to_numpy()[order], med.to_numpy()[order], marker="s", ms=size * 0.7, color=c, lw=1.2, ls="--",
                    label=f"{lib}, median")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("vertices per shape (mean over the pair)")
        ax.set_title(label, fontsize=10, pad=14)
        ax.grid(alpha=0.3, which="both")
        # below the panel: inside it, a legend of several libraries covers their points
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    axes[0].set_ylabel("|error| against the exact reference [mm]")
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


#: Performance series: column of the performance table -> legend label (per-call peers are added
#: from the table's ``<peer>_ns_per_call`` columns).
PERF_SERIES = {"kernel_ns_per_pair": "exact batch kernel (per pair)",
               "paper_ns_per_pair": "paper variant, batch (per pair)",
               "coal_ns_per_pair": "coal, raw call"}


def performance_figure(perf) -> Rendered:
    """ns per pair (log scale) per pair type: the batch kernels, the paper variant, coal's raw call and
    each peer's call through its adapter.

    Parameters
    ----------
    perf : DataFrame
        ``performance.csv``: ``pair`` and the ns columns of :func:`scabench.perf.timing.perf_unit`.
    """
    title = "Time per pair, same run"
    if perf is None or not len(perf) or "pair" not in perf.columns:
        return _empty_figure(title)
    series = {c: lab for c, lab in PERF_SERIES.items() if c in perf.columns}
    for c in perf.columns:
        if c.endswith("_ns_per_call"):
            series[c] = f"{c[: -len('_ns_per_call')]}, library call"
    pairs = perf["pair"].astype(str).tolist()
    fig = _new_figure(figsize=(10.5, 4.8))
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(pairs))
    width = 0.8 / max(1, len(series))
    markers = "o^sDvP*Xh<>"
    for i, (col, label) in enumerate(series.items()):
        y = pd_to_float(perf[col])
        if not np.isfinite(y).any():
            continue
        key = {"kernel_ns_per_pair": "reference", "paper_ns_per_pair": "paper", "coal_ns_per_pair": "coal"}.get(
            col, col[: -len("_ns_per_call")] if col.endswith("_ns_per_call") else col)
        c = color_for(key)
        filled = not col.endswith("_ns_per_call")
        ax.scatter(x - 0.4 + (i + 0.5) * width, y, marker=markers[i % len(markers)], s=36,
                   facecolor=c if filled else "none", edgecolor=c, lw=1.2, label=label, zorder=3)
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels([p.replace("elliptical_capsule", "ell.capsule") for p in pairs], rotation=30, ha="right",
                       fontsize=8)
    ax.set_ylabel("time per pair [ns]")
    ax.grid(axis="y", alpha=0.3, which="both")
    for k in range(1, len(pairs)):
        ax.axvline(k - 0.5, color="0.9", lw=0.8, zorder=0)
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title(title)
    fig.tight_layout()
    return _png(fig)


def pd_to_float(column) -> np.ndarray:
    """A table column as a float array, empty cells (None, "") as NaN."""
    import pandas as pd

    return pd.to_numeric(column, errors="coerce").to_numpy(dtype=float)


def history_figure(history) -> Rendered:
    """Each benchmark's ratio to coal (log scale) across the recorded commits.

    One panel per benchmark function (the name before ``[``), one colour per parameter (the part in
    brackets, e.g. the pair type), solid for the full benchmark sizes and dashed for the quick ones.

    Parameters
    ----------
    history : DataFrame
        :func:`scabench.perf.history.history_table`: ``order``, ``commit``, ``date``, ``suite``,
        ``benchmark``, ``ratio``.
    """
    title = "Kernel time / coal per-call time across recorded commits"
    need = {"order", "commit", "date", "suite", "benchmark", "ratio"}
    if history is None or not len(history) or not need.issubset(history.columns):
        return _empty_figure(title, "no performance history")
    h = history[np.isfinite(pd_to_float(history["ratio"]))].copy()
    if h.empty:
        return _empty_figure(title, "no ratio to coal in the history")
    h["family"] = h["benchmark"].astype(str).str.split("[").str[0]
    h["param"] = [b[len(f) + 1:-1] if b != f else f for b, f in zip(h["benchmark"].astype(str), h["family"], strict=True)]
    commits = list(dict.fromkeys(h.sort_values("order")["commit"]))
    pos = {c: i for i, c in enumerate(commits)}
    families = sorted(h["family"].unique())
    nr, nc = _grid(len(families), max_cols=2)
    fig = _new_figure(figsize=(12, 3.3 * nr + 0.8))
    axes = fig.subplots(nr, nc, squeeze=False, sharex=True)
    styles = {"full": ("-", "o"), "quick": ("--", "^")}
    for k, ax in enumerate(axes.flat):
        if k >= len(families):
            ax.set_visible(False)
            continue
        g = h[h["family"] == families[k]]
        for (param, suite), b in g.groupby(["param", "suite"], sort=True):
            ls, mk = styles.get(suite, (":", "s"))
            b = b.sort_values("order")
            ax.plot([pos[c] for c in b["commit"]], b["ratio"].astype(float), ls=ls, marker=mk, ms=3.5, lw=1.1,
                    color=color_for(param), label=f"{param} ({suite})")
        ax.set_yscale("log")
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_title(families[k], fontsize=9)
        ax.set_ylabel("kernel / coal", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    for ax in axes.flat:
        ax.set_xticks(range(len(commits)))
        ax.set_xticklabels(commits, fontsize=6.5, rotation=45, ha="right")
        ax.tick_params(axis="x", labelbottom=True)
    first, last = (str(h.loc[h["order"].idxmin(), "date"])[:10], str(h.loc[h["order"].idxmax(), "date"])[:10])
    fig.suptitle(f"{title}, {first} to {last} (below 1: faster than coal; solid: full sizes, dashed: quick sizes)",
                 fontsize=10)
    fig.tight_layout()
    return _png(fig)
