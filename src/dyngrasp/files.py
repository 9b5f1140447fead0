"""Where files live: the user cache (URDFs, convex decompositions, build checkpoints), the
user data directory (robots and objects the user registered, and the artifacts built for
them), and the data shipped inside the package; atomic writes.

The user data directory is ``$DYNGRASP_DATA`` when set, else ``$XDG_DATA_HOME/dyngrasp``,
else ``~/.local/share/dyngrasp``. It holds ``robots/<name>/`` and ``objects/<name>/`` (one
registration each) and ``artifacts/{grasps,reachability,quality}/`` laid out as the
package's ``data/`` is. An artifact is looked up in the package first, then there
(:func:`find_artifact`). Registrations are named by :func:`check_registration_name`'s rules.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from dyngrasp.errors import DyngraspError

DATA_DIR = Path(__file__).parent / "data"
#: The artifact kinds, each a folder of :data:`DATA_DIR` and of the user's artifacts.
ARTIFACT_KINDS = ("grasps", "reachability", "quality")


def cache_dir(*parts: str) -> Path:
    """A directory under ``$DYNGRASP_CACHE`` (default ``~/.cache/dyngrasp``), created on use."""
    root = Path(os.environ.get("DYNGRASP_CACHE", Path.home() / ".cache" / "dyngrasp"))
    d = root.joinpath(*parts)
    d.mkdir(parents=True, exist_ok=True)
    return d


def data_home() -> Path:
    """The user data directory (not created here): ``$DYNGRASP_DATA``, else
    ``$XDG_DATA_HOME/dyngrasp``, else ``~/.local/share/dyngrasp``."""
    if os.environ.get("DYNGRASP_DATA"):
        return Path(os.environ["DYNGRASP_DATA"]).expanduser()
    xdg = os.environ.get("XDG_DATA_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".local" / "share"
    return base / "dyngrasp"


def user_artifact_dir(kind: str) -> Path:
    """The user's folder of artifacts of ``kind`` (one of :data:`ARTIFACT_KINDS`)."""
    if kind not in ARTIFACT_KINDS:
        raise ValueError(f"unknown artifact kind {kind!r}")
    return data_home() / "artifacts" / kind


def find_artifact(kind: str, relative: str) -> Path:
    """The artifact file ``relative`` (``"ur5/cube.npz"``) of ``kind``: the package's
    when it ships one, else the user's (which may not exist: where builds write it)."""
    shipped = DATA_DIR / kind / relative
    return shipped if shipped.exists() else user_artifact_dir(kind) / relative


#: A registration name: a lowercase letter, then up to 31 lowercase letters, digits or ``_``.
NAME_CHARS = "abcdefghijklmnopqrstuvwxyz0123456789_"
NAME_MAX = 32


def check_registration_name(
    name: str, what: str, builtin: list[str], registered: list[str]
) -> None:
    """DyngraspError unless ``name`` is a valid new name of a ``what`` ("robot",
    "object"): not one of dyngrasp's own (``builtin``) nor the user's (``registered``)."""
    ok = 0 < len(name) <= NAME_MAX and name[0].isalpha() and set(name) <= set(NAME_CHARS)
    if not ok:
        raise DyngraspError(
            f"{what} name {name[:40]!r} is not allowed: use 1-{NAME_MAX} lowercase letters, "
            "digits and _, starting with a letter"
        )
    if name in builtin:
        raise DyngraspError(f"{name!r} is one of dyngrasp's own {what}s: choose another name")
    if name in registered:
        raise DyngraspError(
            f"you have a {what} named {name!r} already: choose another name or remove it "
            f"with `dyngrasp {what} remove {name}`"
        )


def build_command(robot: str, object_name: str | None = None) -> str:
    """The command that builds the artifacts ``robot`` (with ``object_name``) lacks, as
    the errors that find them missing name it."""
    obj = f" --object {object_name}" if object_name else ""
    return f"`dyngrasp build all --robot {robot}{obj}` (add --quick for a first version in minutes)"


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
