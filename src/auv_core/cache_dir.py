"""Where the suite keeps what it computes once and reuses across processes (compiled solver code, the
ROS parameter descriptors), without importing anything heavy: a node asks for it before CasADi loads."""

from __future__ import annotations

from pathlib import Path


def default_cache_dir() -> Path:
    """``<repo>/.cache/auv_core`` when the package runs from a source tree, else ``~/.cache/auv_core``."""
    repo = Path(__file__).resolve().parents[2]
    if (repo / ".git").exists() or (repo / "ruff.toml").exists():
        return repo / ".cache" / "auv_core"
    return Path.home() / ".cache" / "auv_core"


__all__ = ["default_cache_dir"]
