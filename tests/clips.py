"""Small BVH files cut from a shipped clip, for tests of the dance command."""

from __future__ import annotations

from pathlib import Path

from scabench.motion.data import clip_path

QUICK_CLIP = "cmu_131_01_start_walk_stop"


def short_clip(frames: int, target: Path, source: Path | None = None) -> Path:
    """Write the first ``frames`` frames of a BVH file (default: the quick shipped clip) to ``target``."""
    lines = Path(source or clip_path(QUICK_CLIP)).read_text().splitlines()
    motion = next(i for i, line in enumerate(lines) if line.strip().startswith("Frames:"))
    head = lines[:motion] + [f"Frames: {frames}", lines[motion + 1]]
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(head + lines[motion + 2:motion + 2 + frames]) + "\n")
    return target
