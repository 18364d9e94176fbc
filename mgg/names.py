"""Names that become parts of paths, and the check that a path stays inside its folder.

Object ids, gripper names and stage names end up as file and folder names
(``<out>/<stage>/<gripper>/<object>.h5``, ``<cache>/objects/<object>-<key>.npz``). Each one is
checked where it enters mgg (an object set's listing or ``index.json``, a shard's attributes,
the command line) with :func:`plain_name`, and every path written is checked with
:func:`check_under`, so neither a hostile ``index.json`` nor a crafted shard can make mgg write
outside the folder the user gave.

A plain name keeps its characters (accents, other scripts): only what a file system cannot
hold in one name, or reads as something else, is refused.
"""

from __future__ import annotations

import os
import unicodedata
from pathlib import Path

from mgg.errors import BadName, OutsideFolder

#: longest name in UTF-8 bytes: file systems allow 255, and the cache adds ``.parts-<key>.npz``
MAX_NAME_BYTES = 200


def name_problem(name: object) -> str:
    """Why ``name`` is not a plain name, or '' if it is one."""
    if not isinstance(name, str):
        return f"a {type(name).__name__}, not a string"
    if not name:
        return "empty"
    if name in (".", ".."):
        return "a reference to a folder"
    if name.startswith("."):
        return "starts with '.'"
    if "/" in name or "\\" in name:
        return "contains a path separator"
    if any(unicodedata.category(c) in ("Cc", "Cs") for c in name):
        return "contains a control character"
    if name != name.strip():
        return "starts or ends with white space"
    if len(name.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        return f"longer than {MAX_NAME_BYTES} bytes"
    return ""


def plain_name(name: object, what: str = "name", where: str = "") -> str:
    """``name`` if it is a plain name (see :func:`name_problem`), else :class:`BadName` saying
    which ``what`` ("object id", "gripper", "stage") came from ``where``."""
    problem = name_problem(name)
    if problem:
        raise BadName(what, name, problem, where)
    return str(name)


def check_under(path: str | os.PathLike, folder: str | os.PathLike) -> Path:
    """``path`` if, with every ``..`` resolved, it lies under ``folder``; :class:`OutsideFolder`
    otherwise. Links are not followed: a user may link a stage folder to another disk."""
    path, folder = Path(path), Path(folder)
    real = Path(os.path.normpath(os.path.abspath(path)))
    base = Path(os.path.normpath(os.path.abspath(folder)))
    if real != base and base not in real.parents:
        raise OutsideFolder(path, folder)
    return path
