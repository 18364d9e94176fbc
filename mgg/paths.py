"""Where mgg's folders are: the built-in data (grippers/, objects/, configs/), the user's
gripper folders and the on-disk cache. Every other module asks here, none derives a folder
from its own ``__file__``.

The built-in data is found, in this order, under ``$MGG_HOME``; in the installed package
(``mgg/_data/``, where a wheel or ``pip install .`` puts it); in the source checkout mgg was
installed from with ``pip install -e .`` (the repository's top level).

Environment variables: ``MGG_HOME`` (a folder holding ``grippers/``, ``objects/`` and
``configs/``, overriding the built-in data), ``MGG_GRIPPERS`` (user gripper
folders, ``os.pathsep``-separated; default ``~/.local/share/mgg/grippers``), ``MGG_CACHE``
(default ``~/.cache/mgg``). They are read at each call, never at import.
"""

from __future__ import annotations

import os
from pathlib import Path

from mgg.errors import MggError

_PACKAGE = Path(__file__).resolve().parent


def project_root() -> Path:
    """The folder holding ``grippers/``, ``objects/`` and ``configs/``: ``$MGG_HOME`` if set,
    else the installed package's ``_data/`` (wheel), else the source checkout (editable)."""
    env = os.environ.get("MGG_HOME")
    if env:
        root = Path(env).expanduser()
        if not (root / "grippers").is_dir():
            raise MggError(f"MGG_HOME={env}: no grippers/ folder there; point MGG_HOME at a folder "
                           "holding grippers/, objects/ and configs/, or unset it")
        return root
    for root in (_PACKAGE / "_data", _PACKAGE.parent):
        if (root / "grippers").is_dir() and (root / "configs").is_dir():
            return root
    raise MggError(f"built-in data not found (no {_PACKAGE / '_data'}, no checkout above "
                   f"{_PACKAGE}); reinstall mgg (`pip install mgg-*.whl` or `pip install .`), or "
                   "set MGG_HOME to a folder holding grippers/, objects/ and configs/")


def builtin_grippers_dir() -> Path:
    """The built-in grippers, one folder each."""
    return project_root() / "grippers"


def builtin_objects_dir() -> Path:
    """The built-in object set (meshes and ``index.json``)."""
    return project_root() / "objects"


def configs_dir() -> Path:
    """The shipped run configurations (``quick.toml``, ``default.toml``)."""
    return project_root() / "configs"


def user_grippers_dirs() -> list[Path]:
    """The user's gripper folders in search order: ``$MGG_GRIPPERS`` or
    ``~/.local/share/mgg/grippers`` (``mgg grippers import`` writes into the first)."""
    env = os.environ.get("MGG_GRIPPERS")
    if env:
        return [Path(d).expanduser() for d in env.split(os.pathsep) if d]
    return [Path.home() / ".local" / "share" / "mgg" / "grippers"]


def cache_dir(configured: str | os.PathLike = "") -> Path:
    """The on-disk cache: the configured folder, ``$MGG_CACHE``, or ``~/.cache/mgg``."""
    if configured:
        return Path(configured).expanduser()
    env = os.environ.get("MGG_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "mgg"
