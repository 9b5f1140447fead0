"""Where generated files live: the user cache (URDFs, convex decompositions) and shipped data."""

from __future__ import annotations

import os
from pathlib import Path

DATA_DIR = Path(__file__).parent / "data"


def cache_dir(*parts: str) -> Path:
    """A directory under ``$DYNGRASP_CACHE`` (default ``~/.cache/dyngrasp``), created on use."""
    root = Path(os.environ.get("DYNGRASP_CACHE", Path.home() / ".cache" / "dyngrasp"))
    d = root.joinpath(*parts)
    d.mkdir(parents=True, exist_ok=True)
    return d


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and rename, so readers never see half."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
