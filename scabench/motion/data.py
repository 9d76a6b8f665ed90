"""Where the motion-capture clips are, and proof that they are the right bytes.

A shipped clip is looked up, in this order:

1. ``$SCABENCH_DATA`` if that variable is set (``$SCABENCH_DATA/mocap/<file>`` or
   ``$SCABENCH_DATA/<file>``), otherwise ``../shared/data`` beside the checkout (the repository
   root's sibling folder ``shared/data``);
2. the user cache :func:`scabench.resources.download_dir` (``pooch.os_cache("scabench")``, or
   ``$SCABENCH_CACHE_DIR``), holding earlier downloads;
3. a download with pooch from the public upstream copy named in ``cases/clips.toml``.

Every copy, local or downloaded, must match the sha256 recorded in ``cases/clips.toml``
(SOURCES.md's checksums); a local copy that does not raises :class:`ChecksumError` rather than
being silently replaced. A clip found nowhere raises :class:`ClipNotFoundError` listing every place
that was tried. Clip files are never copied into the repository.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlparse

from scabench import resources
from scabench._toml import Fields, read_toml

__all__ = [
    "CMU_CREDIT",
    "REPO_ROOT",
    "CASES_DIR",
    "CLIPS_REGISTRY",
    "DATA_ENV_VAR",
    "ClipEntry",
    "ChecksumError",
    "ClipNotFoundError",
    "load_clip_registry",
    "shipped_clips",
    "local_data_dir",
    "cache_dir",
    "sha256_of",
    "clip_path",
    "resolve_clip",
    "load_clip",
]

#: Credit line requested by the CMU Graphics Lab; keep it in every report that uses the clips.
CMU_CREDIT = (
    "The data used in this project was obtained from mocap.cs.cmu.edu. "
    "The database was created with funding from NSF EIA-0196217."
)

#: The folder whose sibling ``shared/data`` is the local data of a checkout (the repository root there).
REPO_ROOT = Path(__file__).resolve().parents[2]
CASES_DIR = resources.shipped_root()
CLIPS_REGISTRY = resources.clips_registry()
DATA_ENV_VAR = "SCABENCH_DATA"


class ChecksumError(ValueError):
    """A clip file exists but its sha256 is not the registered one."""


class ClipNotFoundError(FileNotFoundError):
    """A clip is neither available locally nor downloadable."""


@dataclass(frozen=True)
class ClipEntry:
    """One registered clip (a table of ``cases/clips.toml``).

    Attributes
    ----------
    name : str
        Registry key, e.g. ``"cmu_94_01_indian_dance"``.
    file : str
        Path relative to the data folder, POSIX style (``"mocap/<name>.bvh"``).
    sha256 : str
        Lower-case hex digest of the file.
    url : str
        Public upstream copy (https, or file:// for a local mirror).
    trial, description, skeleton_map : str
    frames : int
        Frame count, checked when the clip is loaded.
    fps : float
    first_frame : int
        First frame of the motion proper (05_20 starts with a one-frame T-pose); slice it off
        with ``clip.frames(entry.first_frame)`` before retargeting.
    """

    name: str
    file: str
    sha256: str
    url: str
    trial: str
    frames: int
    fps: float
    skeleton_map: str
    description: str
    first_frame: int = 0

    @property
    def filename(self) -> str:
        return Path(self.file).name


def load_clip_registry(path: str | os.PathLike = CLIPS_REGISTRY) -> dict[str, ClipEntry]:
    """Read and validate a clip registry TOML file.

    Returns
    -------
    dict of str to ClipEntry
    """
    path = Path(path)
    top = Fields(read_toml(path), str(path))
    top.unknown({"schema_version", "clips"})
    clips = top.table_("clips")
    out = {}
    for name in clips.table:
        f = clips.table_(name)
        f.unknown({"file", "sha256", "url", "trial", "frames", "fps", "skeleton_map", "description", "first_frame"})
        digest = f.str("sha256").lower()
        if len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise f.error("sha256", f"expected 64 hex digits, got {digest!r}")
        frames = f.raw("frames")
        if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
            raise f.error("frames", f"expected a positive integer, got {frames!r}")
        first = f.raw("first_frame", 0)
        if not isinstance(first, int) or isinstance(first, bool) or not 0 <= first < frames:
            raise f.error("first_frame", f"expected an integer in [0, {frames}), got {first!r}")
        url = f.str("url")
        if urlparse(url).scheme not in ("https", "http", "file"):
            raise f.error("url", f"expected an https:// or file:// URL, got {url!r}")
        out[name] = ClipEntry(
            name=name,
            file=f.str("file"),
            sha256=digest,
            url=url,
            trial=f.str("trial", ""),
            frames=frames,
            fps=f.number("fps", positive=True),
            skeleton_map=f.str("skeleton_map", ""),
            description=f.str("description", ""),
            first_frame=first,
        )
    return out


def shipped_clips() -> tuple[str, ...]:
    """Names of the registered clips."""
    return tuple(load_clip_registry())


def local_data_dir() -> tuple[Path, str]:
    """The local data folder and why it was chosen.

    Returns
    -------
    path : Path
        ``$SCABENCH_DATA`` if set, else ``<repo>/../shared/data``.
    origin : str
        ``"$SCABENCH_DATA"`` or ``"beside the checkout"``.
    """
    env = os.environ.get(DATA_ENV_VAR)
    if env:
        return Path(env).expanduser(), f"${DATA_ENV_VAR}"
    return REPO_ROOT.parent / "shared" / "data", "beside the checkout"


#: Set to 1 (or pass ``--offline``) to never download: a clip not found locally is an error.
OFFLINE_ENV_VAR = "SCABENCH_OFFLINE"


def offline() -> bool:
    """Whether downloads are switched off (``$SCABENCH_OFFLINE`` set to anything but "", 0 or false)."""
    return os.environ.get(OFFLINE_ENV_VAR, "").strip().lower() not in ("", "0", "false", "no")


def cache_dir() -> Path:
    """The user cache for downloaded clips, :func:`scabench.resources.download_dir`."""
    return resources.download_dir()


_hash_memo: dict[tuple[str, int, int], str] = {}


def sha256_of(path: str | os.PathLike) -> str:
    """Hex sha256 of a file (memoised on path, size and mtime)."""
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _hash_memo:
        digest = hashlib.sha256()
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
        _hash_memo[key] = digest.hexdigest()
    return _hash_memo[key]


def _verify(path: Path, entry: ClipEntry, origin: str) -> Path:
    actual = sha256_of(path)
    if actual != entry.sha256:
        raise ChecksumError(
            f"clip {entry.name}: {path} ({origin}) has sha256 {actual}, expected {entry.sha256} "
            f"(cases/clips.toml). The file is damaged or a different clip; replace it or point "
            f"${DATA_ENV_VAR} elsewhere."
        )
    return path


def _file_downloader(url: str, output_file, pooch_instance=None) -> None:
    """A pooch downloader for file:// URLs (local mirrors and tests)."""
    source = Path(unquote(urlparse(url).path))
    if not source.is_file():
        raise FileNotFoundError(f"no file at {url}")
    if hasattr(output_file, "write"):
        with source.open("rb") as fh:
            shutil.copyfileobj(fh, output_file)
    else:
        shutil.copyfile(source, output_file)


def _download(entry: ClipEntry, cache: Path, downloader=None) -> Path:
    import pooch

    if downloader is None and entry.url.startswith("file:"):
        downloader = _file_downloader
    fetched = pooch.retrieve(
        entry.url,
        known_hash=f"sha256:{entry.sha256}",
        fname=entry.filename,
        path=cache,
        downloader=downloader,
        progressbar=False,
    )
    return Path(fetched)


def clip_path(
    name: str,
    *,
    registry: dict[str, ClipEntry] | None = None,
    download: bool = True,
    cache: str | os.PathLike | None = None,
    downloader=None,
) -> Path:
    """Path of a verified local copy of a registered clip, downloading it if needed.

    Parameters
    ----------
    name : str
        A key of the registry, e.g. ``"cmu_94_01_indian_dance"``.
    registry : dict of str to ClipEntry, optional
        Default :func:`load_clip_registry` of ``cases/clips.toml``.
    download : bool
        Fall back to downloading into the cache (default True; never when :func:`offline`).
    cache : path-like, optional
        Download folder (default :func:`cache_dir`).
    downloader : callable, optional
        A pooch downloader ``(url, output_file, pooch)``; file:// URLs get a copying one.

    Returns
    -------
    Path

    Raises
    ------
    KeyError
        For an unregistered name (the message lists the registered ones).
    ChecksumError
        If a copy has the wrong sha256.
    ClipNotFoundError
        If no copy exists and downloading is off or fails; lists every place tried.
    """
    registry = load_clip_registry() if registry is None else registry
    download = download and not offline()
    if name not in registry:
        raise KeyError(f"unknown clip {name!r}; registered clips: {', '.join(registry)}")
    entry = registry[name]
    data, origin = local_data_dir()
    tried = []
    for candidate in (data / entry.file, data / entry.filename):
        tried.append(f"{candidate} ({origin})")
        if candidate.is_file():
            return _verify(candidate, entry, origin)
    cache = Path(cache) if cache is not None else cache_dir()
    cached = cache / entry.filename
    tried.append(f"{cached} (download cache)")
    if cached.is_file() and sha256_of(cached) == entry.sha256:
        return cached
    if not download:
        why = f"${OFFLINE_ENV_VAR} is set" if offline() else "downloading disabled"
        raise ClipNotFoundError(f"clip {name} not found; looked in: " + "; ".join(tried) + f" ({why})")
    try:
        return _download(entry, cache, downloader)
    except Exception as exc:  # network, permissions, or pooch's own hash check
        if isinstance(exc, ValueError) and "hash" in str(exc).lower():
            raise ChecksumError(f"clip {name}: download from {entry.url} failed its sha256 check: {exc}") from exc
        raise ClipNotFoundError(
            f"clip {name} not found; looked in: " + "; ".join(tried) + f"; download from {entry.url} failed: {exc}"
        ) from exc


def resolve_clip(name_or_path: str | os.PathLike, **kwargs) -> Path:
    """A registered clip name (see :func:`clip_path`) or the path of any BVH file."""
    text = os.fspath(name_or_path)
    registry = kwargs.get("registry") or load_clip_registry()
    if text in registry:
        kwargs["registry"] = registry
        return clip_path(text, **kwargs)
    path = Path(text).expanduser()
    if path.is_file():
        return path
    raise ClipNotFoundError(f"{text!r} is neither a registered clip ({', '.join(registry)}) nor an existing file")


def load_clip(name_or_path: str | os.PathLike, **kwargs):
    """Load a registered clip (checksum verified, frame count checked) or any BVH file.

    Returns
    -------
    scabench.motion.mocap.BvhClip
        A registered clip is named after its registry key.
    """
    from scabench.motion.mocap.bvh import load_bvh

    registry = kwargs.get("registry") or load_clip_registry()
    kwargs["registry"] = registry
    path = resolve_clip(name_or_path, **kwargs)
    text = os.fspath(name_or_path)
    if text not in registry:
        return load_bvh(path)
    clip = load_bvh(path, name=text)
    if clip.n_frames != registry[text].frames:
        raise ValueError(f"{path}: {clip.n_frames} frames, cases/clips.toml says {registry[text].frames}")
    return clip
