"""Where generated files live: the user cache (URDFs, convex decompositions) and shipped data."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

DATA_DIR = Path(__file__).parent / "data"


def cache_dir(*parts: str) -> Path:
    """A directory under ``$DYNGRASP_CACHE`` (default ``~/.cache/dyngrasp``), created on use."""
    root = Path(os.environ.get("DYNGRASP_CACHE", Path.home() / ".cache" / "dyngrasp"))
    d = root.joinpath(*parts)
    d.mkdir(parents=True, exist_ok=True)
    return d


def atomic_write(path: Path, write: Callable[[Path], None], suffix: str = ".tmp") -> None:
    """Write ``path`` by calling ``write`` on a temporary file beside it (its name ending
    in ``suffix``, for writers that choose the format by extension) and renaming it into
    place, so readers never see half; on failure the temporary file is removed and the
    error raised."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}{suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and rename, so readers never see
    half; on failure the temporary file is removed and the OSError raised."""
    atomic_write(path, lambda tmp: tmp.write_text(text))
