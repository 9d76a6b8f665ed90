"""Figures for the report: the humanoid's collision volumes, distance and joint-angle traces,
accuracy and timing summaries.

Every function returns PNG bytes (matplotlib, Agg backend, no display). Geometry comes only from
:func:`scabench.humanoid.volumes.volume_poses`; this module only draws outlines of the volumes it is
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
    "time_per_query_figure",
    "to_data_uri",
    "color_for",
]

DPI = 110
FIGSIZE = (8, 4.5)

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
    if label in _FIXED:
        return _FIXED[label]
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


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return buf.getvalue()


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
    from .humanoid.volumes import volume_poses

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
    """Minimum distance (cm) over time, one line per label (paper Fig. 3).

    Parameters
    ----------
    t : array, shape (T,)
        Time [s].
    series : dict label -> array (T,)
        Minimum distance in cm.
    threshold : float
        Drawn as a dashed horizontal line (cm), 0 = contact.
    band : float or (lo, hi), optional
        Shaded joining band in cm, e.g. ``2.0`` for d_t = 2 cm (shades 0..2).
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
        ax.axhspan(lo, hi, color="0.85", alpha=0.6, zorder=0, label=f"joining band ({lo:g}–{hi:g} cm)")
    ax.axhline(float(threshold), color="k", ls="--", lw=1.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("minimum distance [cm]")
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
    axes = fig.subplots(2, len(models), sharex=True, squeeze=False)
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
            ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=8)
            if r == 0:
                ax.set_title(f"{model} collision model", fontsize=9)
            if r == 1:
                ax.set_xlabel("theta_col [deg]")
    axes[0, -1].legend(fontsize=7, loc="upper right")
    fig.suptitle("theta_col sensitivity, arms-torso scope, all clips")
    return _png(fig)


# ----------------------------------------------------------------------------- accuracy / timing

def _grid(n):
    cols = min(5, max(1, n))
    rows = int(np.ceil(n / cols))
    return rows, cols


def error_distribution_figure(rows) -> bytes:
    """log10(|error| + 1e-17) per backend, one panel per pair type (status == "ok" rows only)."""
    title = "Distance error vs exact reference"
    need = {"pair", "backend", "status", "abs_error"}
    if rows is None or len(rows) == 0 or not need.issubset(rows.columns):
        return _empty_figure(title)
    ok = rows[rows["status"] == "ok"]
    ok = ok[np.isfinite(ok["abs_error"].astype(float))]
    if ok.empty:
        return _empty_figure(title)
    pairs = sorted(ok["pair"].astype(str).unique())
    backends = list(dict.fromkeys(sorted(ok["backend"].astype(str).unique(), key=_backend_order)))
    nr, nc = _grid(len(pairs))
    fig = _new_figure(figsize=(max(FIGSIZE[0], 2.2 * nc), max(FIGSIZE[1], 2.6 * nr)))
    axes = fig.subplots(nr, nc, sharey=True, squeeze=False)
    rng = np.random.default_rng(0)
    for k, ax in enumerate(axes.flat):
        if k >= len(pairs):
            ax.set_visible(False)
            continue
        pair = pairs[k]
        g = ok[ok["pair"].astype(str) == pair]
        vals, pos, cols = [], [], []
        for i, be in enumerate(backends):
            v = np.log10(g.loc[g["backend"].astype(str) == be, "abs_error"].astype(float).to_numpy() + 1e-17)
            if v.size:
                vals.append(v)
                pos.append(i)
                cols.append(color_for(be))
        if vals:
            bp = ax.boxplot(vals, positions=pos, widths=0.6, showfliers=False, patch_artist=True)
            for patch, c in zip(bp["boxes"], cols, strict=True):
                patch.set_facecolor(matplotlib.colors.to_rgba(c, 0.25))
                patch.set_edgecolor(c)
            for med in bp["medians"]:
                med.set_color("k")
            for v, p, c in zip(vals, pos, cols, strict=True):
                jitter = rng.uniform(-0.18, 0.18, v.size)
                ax.scatter(p + jitter, v, s=8, color=c, alpha=0.6, lw=0, zorder=3)
        else:
            _no_data(ax)
        ax.set_xticks(range(len(backends)))
        ax.set_xticklabels(backends, rotation=60, ha="right", fontsize=7)
        ax.set_xlim(-0.6, len(backends) - 0.4)
        ax.set_title(pair, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.tick_params(axis="y", labelsize=8)
    for r in range(nr):
        axes[r, 0].set_ylabel("log10 |error| [m]", fontsize=8)
    fig.suptitle(title)
    return _png(fig)


def _backend_order(name: str):
    order = list(_FIXED)
    return (order.index(name) if name in order else len(order), name)


def time_per_query_figure(rows) -> bytes:
    """Median time per query (microseconds, log scale) per backend, grouped bars per pair type."""
    title = "Median time per query"
    need = {"pair", "backend", "time_s"}
    if rows is None or len(rows) == 0 or not need.issubset(rows.columns):
        return _empty_figure(title)
    d = rows[["pair", "backend", "time_s"]].copy()
    if "status" in rows.columns:
        d = d[rows["status"] == "ok"]
    d["time_s"] = d["time_s"].astype(float)
    d = d[np.isfinite(d["time_s"]) & (d["time_s"] > 0)]
    if d.empty:
        return _empty_figure(title)
    d["pair"] = d["pair"].astype(str)
    d["backend"] = d["backend"].astype(str)
    med = d.groupby(["pair", "backend"])["time_s"].median() * 1e6
    pairs = sorted(d["pair"].unique())
    backends = sorted(d["backend"].unique(), key=_backend_order)
    fig = _new_figure(figsize=(max(FIGSIZE[0], 0.9 * len(pairs) + 2), FIGSIZE[1]))
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(1, len(backends))
    x = np.arange(len(pairs))
    for i, be in enumerate(backends):
        h = np.array([med.get((p, be), np.nan) for p in pairs])
        ax.bar(x - 0.4 + (i + 0.5) * width, h, width=width, color=color_for(be), label=be)
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels(pairs, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("median time per query [µs]")
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=1 if len(backends) <= 12 else 2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(title)
    return _png(fig)
