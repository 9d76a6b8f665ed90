"""Biovision hierarchy (BVH) motion capture: parsing and forward kinematics.

A small parser for the clips this project ships (the CMU "cgspeed" conversions) and for BVH files
in general: any joint may carry any subset of the six channels in any order, rotation channels
compose in the order the file lists them, line endings may be mixed, and a malformed file raises
:class:`ValueError` naming the file and the line.

Conventions are those of the BVH format: a joint's local transform is ``offset + (position
channels)`` then ``R = R_c1(a1) @ R_c2(a2) @ R_c3(a3)`` for channels listed ``c1 c2 c3`` (degrees
in the file); globally ``R_j = R_parent @ R_local``, ``p_j = p_parent + R_parent @ t_local``.
Positions stay in the file's units; conversion to metres belongs to the skeleton map.

Details (and why not bvhio, bvh or pybvh): docs/motion.md#bvh
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["BvhClip", "load_bvh", "parse_bvh", "global_transforms", "joint_positions", "euler_to_matrix"]

_POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_VALID_CHANNELS = _POSITION_CHANNELS + _ROTATION_CHANNELS

# Frame Time is usually written with 7 significant digits (.0083333 for 120 fps); a rate within this
# relative distance of an integer is taken to be that integer.
_RATE_SNAP_RTOL = 1e-4
#: Accepted Frame Time, seconds: 10 kHz to 0.1 Hz (a 1e-320 or 1e300 s frame is a broken file).
_FRAME_TIME_RANGE_S = (1e-4, 10.0)


@dataclass(frozen=True, eq=False)
class BvhClip:
    """A parsed BVH file: skeleton (hierarchy, offsets, channels) and motion.

    Attributes
    ----------
    name : str
        File stem, or the name given to :func:`parse_bvh`.
    source : str
        Where it came from (a path, or ``"<string>"``); used in error messages.
    joint_names : tuple of str, length J
        Joints in file order (parents before children). End sites are included, named
        ``"<parent>_End"`` (a suffix ``_2``, ``_3`` is added if the parent has several).
    parents : ndarray of int, shape (J,)
        Index of each joint's parent, -1 for the root.
    offsets : ndarray, shape (J, 3)
        OFFSET of each joint in its parent's frame (file units).
    is_end_site : ndarray of bool, shape (J,)
    channels : tuple of tuple of str, length J
        The channel names of each joint, in file order (empty for end sites).
    channel_start : ndarray of int, shape (J,)
        Column of each joint's first channel in :attr:`motion`.
    motion : ndarray, shape (T, C)
        Channel values per frame as in the file (degrees for rotations).
    frame_time : float
        Seconds per frame, as written in the file.
    """

    name: str
    source: str
    joint_names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    is_end_site: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    channel_start: np.ndarray
    motion: np.ndarray
    frame_time: float
    _index: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        for array in (self.parents, self.offsets, self.is_end_site, self.channel_start, self.motion):
            array.setflags(write=False)
        self._index.update({n: i for i, n in enumerate(self.joint_names)})

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_channels(self) -> int:
        return self.motion.shape[1]

    @property
    def fps(self) -> float:
        """Frame rate ``1 / frame_time``, snapped to an integer when within 1e-4 relative of one."""
        rate = 1.0 / self.frame_time
        nearest = round(rate)
        return float(nearest) if nearest > 0 and abs(rate - nearest) <= _RATE_SNAP_RTOL * rate else rate

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.n_frames - 1) / self.fps

    def joint_index(self, name: str) -> int:
        """Index of joint ``name``; raises KeyError listing the joints if absent."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{self.source}: no joint {name!r}; joints are {', '.join(self.joint_names)}") from None

    def has_joint(self, name: str) -> bool:
        return name in self._index

    def channel_values(self, joint: str) -> np.ndarray:
        """The motion columns of one joint, shape (T, n_channels_of_joint)."""
        j = self.joint_index(joint)
        start = int(self.channel_start[j])
        return self.motion[:, start : start + len(self.channels[j])]

    def frames(self, start: int | None = None, stop: int | None = None, step: int | None = None) -> BvhClip:
        """A clip holding a slice of the frames (same skeleton)."""
        motion = np.ascontiguousarray(self.motion[slice(start, stop, step)])
        frame_time = self.frame_time * (step or 1)
        return BvhClip(
            self.name,
            self.source,
            self.joint_names,
            self.parents.copy(),
            self.offsets.copy(),
            self.is_end_site.copy(),
            self.channels,
            self.channel_start.copy(),
            motion,
            frame_time,
        )

    def __repr__(self) -> str:
        return f"BvhClip({self.name!r}, {self.n_joints} joints, {self.n_frames} frames @ {self.fps:g} fps)"


class _Lines:
    """Line cursor over the text with 1-based line numbers, skipping blank lines."""

    def __init__(self, lines: list[str], source: str):
        self.lines = lines
        self.source = source
        self.i = 0

    def error(self, message: str, lineno: int | None = None) -> ValueError:
        where = lineno if lineno is not None else self.i
        return ValueError(f"{self.source}, line {where}: {message}")

    def next(self, expected: str) -> tuple[list[str], int]:
        while self.i < len(self.lines):
            self.i += 1
            tokens = self.lines[self.i - 1].split()
            if tokens:
                return tokens, self.i
        raise ValueError(f"{self.source}, line {len(self.lines)}: unexpected end of file, expected {expected}")


def _split_lines(text: str) -> list[str]:
    # str.splitlines would also split on form feeds and unicode separators and shift line numbers.
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _parse_float(cur: _Lines, token: str, what: str, lineno: int) -> float:
    try:
        value = float(token)
    except ValueError:
        raise cur.error(f"{what}: expected a number, got {token!r}", lineno) from None
    if not np.isfinite(value):
        raise cur.error(f"{what}: must be finite, got {token!r}", lineno)
    return value


def parse_bvh(text: str, name: str = "clip", source: str = "<string>") -> BvhClip:
    """Parse BVH text.

    Parameters
    ----------
    text : str
        The whole file; any mix of CRLF, LF and CR line endings.
    name : str
        Name given to the clip.
    source : str
        Shown in error messages (normally the file path).

    Returns
    -------
    BvhClip

    Raises
    ------
    ValueError
        On any malformed input, with ``source`` and the 1-based line number.
    """
    cur = _Lines(_split_lines(text), source)
    tokens, lineno = cur.next("HIERARCHY")
    if tokens[0] != "HIERARCHY":
        raise cur.error(f"expected HIERARCHY, got {tokens[0]!r}", lineno)
    tree = _parse_hierarchy(cur)
    n_frames, frame_time = _parse_motion_header(cur)
    starts = np.cumsum([0] + [len(c) for c in tree.channels[:-1]]).astype(np.int64)
    motion = _parse_motion(cur, n_frames, sum(len(c) for c in tree.channels))
    return BvhClip(
        name=name,
        source=source,
        joint_names=tuple(tree.names),
        parents=np.array(tree.parents, dtype=np.int64),
        offsets=np.array(tree.offsets, dtype=np.float64).reshape(-1, 3),
        is_end_site=np.array(tree.end_site, dtype=bool),
        channels=tuple(tree.channels),
        channel_start=starts,
        motion=motion,
        frame_time=frame_time,
    )


class _Hierarchy:
    """The joint tree as it is read, with the checks of each HIERARCHY line."""

    def __init__(self, cur: _Lines):
        self.cur = cur
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float] | None] = []
        self.end_site: list[bool] = []
        self.channels: list[tuple[str, ...] | None] = []
        self.stack: list[int] = []  # open joint blocks
        self.end_counts: dict[int, int] = {}

    @property
    def current(self) -> int | None:
        return self.stack[-1] if self.stack else None

    def open(self, kind: str, joint_name: str, decl_line: int) -> None:
        """A ROOT, JOINT or End Site declaration and its opening brace."""
        cur = self.cur
        brace_on_line = joint_name.endswith("{")
        if brace_on_line:
            joint_name = joint_name[:-1].rstrip()
        if kind == "End":
            parent = self.stack[-1]
            self.end_counts[parent] = self.end_counts.get(parent, 0) + 1
            suffix = "" if self.end_counts[parent] == 1 else f"_{self.end_counts[parent]}"
            joint_name = f"{self.names[parent]}_End{suffix}"
        elif not joint_name:
            raise cur.error(f"{kind} without a name", decl_line)
        elif joint_name in self.names:
            raise cur.error(f"duplicate joint name {joint_name!r}", decl_line)
        if not brace_on_line:
            tokens, lineno = cur.next("'{'")
            if tokens != ["{"]:
                raise cur.error(f"expected '{{' after {kind} {joint_name}, got {' '.join(tokens)!r}", lineno)
        self.names.append(joint_name)
        self.parents.append(self.current if self.stack else -1)
        self.offsets.append(None)
        self.end_site.append(kind == "End")
        self.channels.append(() if kind == "End" else None)
        self.stack.append(len(self.names) - 1)

    def offset(self, tokens: list[str], lineno: int) -> None:
        cur, current = self.cur, self.current
        if current is None:
            raise cur.error("OFFSET outside a joint block", lineno)
        if len(tokens) != 4:
            raise cur.error(f"OFFSET needs 3 numbers, got {len(tokens) - 1}", lineno)
        if self.offsets[current] is not None:
            raise cur.error(f"second OFFSET for {self.names[current]}", lineno)
        self.offsets[current] = [_parse_float(cur, t, "OFFSET", lineno) for t in tokens[1:]]

    def channel_line(self, tokens: list[str], lineno: int) -> None:
        cur, current = self.cur, self.current
        if current is None or self.end_site[current]:
            raise cur.error("CHANNELS outside a joint block (End Site has no channels)", lineno)
        if self.channels[current] is not None:
            raise cur.error(f"second CHANNELS for {self.names[current]}", lineno)
        try:
            count = int(tokens[1]) if len(tokens) > 1 else -1
        except ValueError:
            raise cur.error(f"CHANNELS count must be an integer, got {tokens[1]!r}", lineno) from None
        listed = tuple(tokens[2:])
        if count != len(listed) or not 0 <= count <= 6:
            raise cur.error(f"CHANNELS declares {count} channels but lists {len(listed)}", lineno)
        bad = [c for c in listed if c not in _VALID_CHANNELS]
        if bad:
            raise cur.error(f"unknown channel {bad[0]!r} (valid: {' '.join(_VALID_CHANNELS)})", lineno)
        if len(set(listed)) != len(listed):
            raise cur.error(f"repeated channel in {' '.join(listed)}", lineno)
        self.channels[current] = listed

    def close(self, lineno: int) -> bool:
        """A closing brace; True once the ROOT block is closed."""
        cur, current = self.cur, self.current
        if current is None:
            raise cur.error("unmatched '}'", lineno)
        if self.offsets[current] is None:
            raise cur.error(f"joint {self.names[current]} has no OFFSET", lineno)
        if self.channels[current] is None:
            raise cur.error(f"joint {self.names[current]} has no CHANNELS line", lineno)
        self.stack.pop()
        return not self.stack


def _parse_hierarchy(cur: _Lines) -> _Hierarchy:
    """The lines from ROOT to the brace that closes it."""
    tree = _Hierarchy(cur)
    tokens, lineno = cur.next("ROOT")
    if tokens[0] != "ROOT" or len(tokens) < 2:
        raise cur.error(f"expected 'ROOT <name>', got {' '.join(tokens)!r}", lineno)
    pending = ("ROOT", " ".join(tokens[1:]), lineno)
    while True:
        if pending is not None:
            tree.open(*pending)
            pending = None
        tokens, lineno = cur.next("'}'")
        head, current = tokens[0], tree.current
        if head == "OFFSET":
            tree.offset(tokens, lineno)
        elif head == "CHANNELS":
            tree.channel_line(tokens, lineno)
        elif head == "JOINT":
            if current is None:
                raise cur.error("JOINT outside the ROOT block (only one ROOT is supported)", lineno)
            if tree.end_site[current]:
                raise cur.error("JOINT inside an End Site", lineno)
            pending = ("JOINT", " ".join(tokens[1:]), lineno)
        elif head == "End":
            if len(tokens) < 2 or tokens[1] not in ("Site", "Site{"):
                raise cur.error(f"expected 'End Site', got {' '.join(tokens)!r}", lineno)
            if current is None or tree.end_site[current]:
                raise cur.error("End Site outside a joint block", lineno)
            pending = ("End", "{" if tokens[1].endswith("{") or tokens[-1] == "{" else "", lineno)
        elif head == "}":
            if tree.close(lineno):
                return tree
        elif head == "ROOT":
            raise cur.error("a second ROOT is not supported", lineno)
        else:
            raise cur.error(f"unexpected {head!r} in HIERARCHY", lineno)


def _parse_motion_header(cur: _Lines) -> tuple[int, float]:
    """The MOTION, Frames and Frame Time lines: the declared frame count and the frame time (s)."""
    tokens, lineno = cur.next("MOTION")
    if tokens != ["MOTION"]:
        raise cur.error(f"expected MOTION, got {' '.join(tokens)!r}", lineno)
    tokens, lineno = cur.next("'Frames: <n>'")
    if len(tokens) != 2 or tokens[0] != "Frames:":
        raise cur.error(f"expected 'Frames: <n>', got {' '.join(tokens)!r}", lineno)
    try:
        n_frames = int(tokens[1])
    except ValueError:
        raise cur.error(f"Frames must be an integer, got {tokens[1]!r}", lineno) from None
    if n_frames < 1:
        raise cur.error(f"Frames must be >= 1, got {n_frames}", lineno)
    tokens, lineno = cur.next("'Frame Time: <seconds>'")
    if len(tokens) != 3 or tokens[:2] != ["Frame", "Time:"]:
        raise cur.error(f"expected 'Frame Time: <seconds>', got {' '.join(tokens)!r}", lineno)
    frame_time = _parse_float(cur, tokens[2], "Frame Time", lineno)
    if not _FRAME_TIME_RANGE_S[0] <= frame_time <= _FRAME_TIME_RANGE_S[1]:
        raise cur.error(f"Frame Time must be between {_FRAME_TIME_RANGE_S[0]:g} and {_FRAME_TIME_RANGE_S[1]:g} s "
                        f"(10 kHz to 0.1 Hz), got {tokens[2]}", lineno)
    return n_frames, frame_time


def _parse_motion(cur: _Lines, n_frames: int, n_channels: int) -> np.ndarray:
    first = cur.i  # 0-based index of the first line after "Frame Time"
    lines = cur.lines[first:]
    while lines and not lines[-1].strip():
        lines.pop()
    if n_channels == 0:
        raise cur.error("the hierarchy declares no channels")
    if n_frames > len(lines):
        # Checked before anything of that size is allocated.
        raise cur.error(f"Frames declares {n_frames} frames but the file has {len(lines)}", first + len(lines))
    # Fast path: numpy's C reader; on any problem rescan line by line to say where.
    if len(lines) == n_frames and all(lines):
        try:
            motion = np.loadtxt(io.StringIO("\n".join(lines)), dtype=np.float64, ndmin=2, comments=None)
        except ValueError:
            motion = None
        if motion is not None and motion.shape == (n_frames, n_channels) and np.all(np.isfinite(motion)):
            return motion
    return _parse_motion_slow(cur, lines, first, n_frames, n_channels)


def _parse_motion_slow(cur: _Lines, lines: list[str], first: int, n_frames: int, n_channels: int) -> np.ndarray:
    motion = np.empty((n_frames, n_channels))
    row = 0
    for k, line in enumerate(lines):
        lineno = first + k + 1
        tokens = line.split()
        if not tokens:
            raise cur.error("blank line inside the motion data", lineno)
        if row == n_frames:
            raise cur.error(f"more motion lines than the {n_frames} declared by Frames", lineno)
        if len(tokens) != n_channels:
            raise cur.error(f"frame {row} has {len(tokens)} values, the hierarchy declares {n_channels} channels", lineno)
        for c, token in enumerate(tokens):
            motion[row, c] = _parse_float(cur, token, f"frame {row}, channel {c}", lineno)
        row += 1
    if row != n_frames:
        raise cur.error(f"Frames declares {n_frames} frames but the file has {row}", first + len(lines))
    return motion


def load_bvh(path: str | os.PathLike, name: str | None = None) -> BvhClip:
    """Load a BVH file.

    Parameters
    ----------
    path : str or path-like
    name : str, optional
        Name of the clip (default: the file stem).

    Returns
    -------
    BvhClip

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it is malformed (the message names the file and line).
    """
    path = Path(path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        lineno = data[: exc.start].count(b"\n") + 1
        raise ValueError(f"{path}, line {lineno}: not UTF-8/ASCII text ({exc.reason})") from None
    return parse_bvh(text, name=name or path.stem, source=str(path))


_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about a coordinate axis, shape (T, 3, 3), angle in radians, shape (T,)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def euler_to_matrix(order: str, angles_deg: np.ndarray) -> np.ndarray:
    """Intrinsic rotation ``R_a1 @ R_a2 @ ...`` for axes ``order`` (e.g. ``"ZXY"``), BVH style.

    Parameters
    ----------
    order : str
        Axis letters, 1 to 3 of them.
    angles_deg : array-like, shape (..., len(order))
        Angles in degrees.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    angles = np.radians(np.asarray(angles_deg, dtype=np.float64))
    result = None
    for k, letter in enumerate(order):
        m = _elementary(_AXIS_INDEX[letter], angles[..., k])
        result = m if result is None else result @ m
    return result


def global_transforms(clip: BvhClip, frames=None) -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions and orientations, vectorised over frames.

    Parameters
    ----------
    clip : BvhClip
    frames : int, slice or array of int, optional
        Frames to evaluate (default all).

    Returns
    -------
    positions : ndarray, shape (T, J, 3)
        File units.
    rotations : ndarray, shape (T, J, 3, 3)
        Columns are the joint frame's axes in world coordinates.
    """
    motion = clip.motion if frames is None else np.atleast_2d(clip.motion[frames])
    n = motion.shape[0]
    positions = np.empty((n, clip.n_joints, 3))
    rotations = np.empty((n, clip.n_joints, 3, 3))
    for j in range(clip.n_joints):
        start = int(clip.channel_start[j])
        translation = np.broadcast_to(clip.offsets[j], (n, 3)).copy()
        rot_axes, rot_cols = "", []
        for k, channel in enumerate(clip.channels[j]):
            if channel in _POSITION_CHANNELS:
                translation[:, _AXIS_INDEX[channel[0]]] += motion[:, start + k]
            else:
                rot_axes += channel[0]
                rot_cols.append(start + k)
        p = clip.parents[j]
        if p < 0:
            positions[:, j] = translation
            local = euler_to_matrix(rot_axes, motion[:, rot_cols]) if rot_axes else np.broadcast_to(np.eye(3), (n, 3, 3))
            rotations[:, j] = local
            continue
        parent_rotation = rotations[:, p]
        positions[:, j] = positions[:, p] + np.einsum("tik,tk->ti", parent_rotation, translation)
        rotations[:, j] = parent_rotation @ euler_to_matrix(rot_axes, motion[:, rot_cols]) if rot_axes else parent_rotation
    return positions, rotations


def joint_positions(clip: BvhClip, frames=None) -> np.ndarray:
    """Global joint positions, shape (T, J, 3), in file units (see :func:`global_transforms`)."""
    return global_transforms(clip, frames)[0]
