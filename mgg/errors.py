"""The one error tree. Every message says what is wrong and how to fix it."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence


class MggError(Exception):
    """Base of every error mgg raises on purpose; the CLI prints it as one line."""


def _names(choices: Iterable[object], limit: int = 40) -> str:
    items = [str(c) for c in choices]
    more = f", ... ({len(items) - limit} more)" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more if items else "none"


class ConfigError(MggError):
    """A configuration value is missing, of the wrong type, or out of range."""


class ConfigValueError(ConfigError):
    """A config key's value that is not allowed: ``key`` (``section.name``), the bad ``value``
    and a description of what is allowed (``allowed``)."""

    def __init__(self, key: str, value: object, problem: str, allowed: str = "") -> None:
        self.key, self.value, self.allowed = key, value, allowed
        tail = f"; allowed: {allowed}" if allowed else ""
        super().__init__(f"{key} = {value!r} {problem}{tail}")


def _number(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


class OutOfRange(ConfigValueError):
    """A number outside its interval: ``lo``/``hi`` (None = unbounded), ``lo_open`` excludes ``lo``."""

    def __init__(self, key: str, value: float, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False) -> None:
        self.lo, self.hi = lo, hi
        lo_s = "-inf" if lo is None else _number(lo)
        hi_s = "inf" if hi is None else _number(hi)
        super().__init__(key, value, "is out of range", f"{'(' if lo_open else '['}{lo_s}, {hi_s}]")


class NotAllowed(ConfigValueError):
    """A value that is not one of the allowed choices (a ``Literal``)."""

    def __init__(self, key: str, value: object, choices: Iterable[object]) -> None:
        self.choices = tuple(choices)
        super().__init__(key, value, "is not allowed", ", ".join(repr(c) for c in self.choices))


class WrongType(ConfigValueError):
    """A value of the wrong type: ``expected`` is e.g. 'a number', 'a boolean'."""

    def __init__(self, key: str, value: object, expected: str, allowed: str = "") -> None:
        self.expected = expected
        super().__init__(key, value, f"is not {expected}", allowed)


class UnknownKey(ConfigError):
    """A config key or section (``kind``) that the configuration does not have."""

    def __init__(self, key: str, known: Iterable[str], kind: str = "key") -> None:
        self.key, self.known = key, tuple(sorted(known))
        name = key.rsplit(".", 1)[-1].strip("[]")
        super().__init__(f"{key} is not a known {kind}{suggest(name, self.known)}; "
                         f"allowed: {', '.join(self.known)}")


class ConfigMismatch(ConfigError):
    """An output folder holds shards made with another configuration: ``diffs`` lists
    ``section.key: old -> new``."""

    def __init__(self, folder: object, diffs: Sequence[str]) -> None:
        self.folder, self.diffs = folder, tuple(diffs)
        more = f" (and {len(diffs) - 3} more)" if len(diffs) > 3 else ""
        super().__init__(f"{folder} holds a run with another configuration "
                         f"({'; '.join(self.diffs[:3])}{more}); use another --out, or the same "
                         "config to resume it")


class UnknownName(MggError):
    """A name that is not among the known ones; the message lists them and the closest one.

    ``what`` says what kind of name it is ("gripper", "object"), ``where`` where it came from
    (a set, a folder, an option), ``hint`` how to list the names.
    """

    what = "name"

    def __init__(self, name: object, known: Iterable[object] = (), *, where: str = "",
                 hint: str = "") -> None:
        self.name, self.known = str(name), tuple(str(k) for k in known)
        at = f" in {where}" if where else ""
        tail = f"; {hint}" if hint else ""
        super().__init__(f"unknown {self.what} {self.name!r}{at}{suggest(self.name, self.known)}; "
                         f"known: {_names(self.known)}{tail}")


class UnknownGripper(UnknownName):
    """A gripper name that no registry holds (``known``: the registry's names)."""

    what = "gripper"


class UnknownObject(UnknownName):
    """An object id that its set does not hold (``known``: the set's ids, ``where``: the set).

    Called with one argument only, it is taken as a whole message (call sites not yet passing
    the facts).
    """

    what = "object"

    def __init__(self, name: object, known: Iterable[object] | None = None, *, where: str = "",
                 hint: str = "") -> None:
        if known is None and not where and not hint:
            self.name, self.known = str(name), ()
            MggError.__init__(self, str(name))
            return
        super().__init__(name, known or (), where=where, hint=hint)


class ObjectSetError(UnknownObject):
    """An object set (``set_spec``: a name, a folder or a mesh file) that cannot be listed:
    ``problem`` says why, ``allowed`` what would do."""

    def __init__(self, set_spec: object, problem: str, allowed: str = "") -> None:
        self.set_spec, self.problem = str(set_spec), problem
        tail = f"; allowed: {allowed}" if allowed else ""
        MggError.__init__(self, f"object set {self.set_spec!r}: {problem}{tail}")
        self.name, self.known = self.set_spec, ()


class GripperSpecError(MggError):
    """A gripper's spec file or model is inconsistent."""


class MeshError(MggError):
    """A mesh that cannot be loaded, repaired or prepared."""


class ShardError(MggError):
    """A shard that is missing, truncated, of an unknown schema or missing a field."""


class CorruptShard(ShardError):
    """A shard whose bytes fail their checksum or cannot be read back (``path``, ``problem``)."""

    def __init__(self, path: object, problem: str) -> None:
        self.path, self.problem = path, problem
        super().__init__(f"{path}: corrupt shard ({problem}); run the command that wrote it again "
                         "on its folder: the corrupt file is moved aside and the shard redone")


class BadName(MggError):
    """A name that would become part of a path but is not a plain name (``what``: "object id",
    "gripper", "stage"; ``where``: the file or option it came from)."""

    def __init__(self, what: str, name: object, problem: str, where: str = "") -> None:
        self.what, self.name, self.problem = what, name, problem
        at = f"{where}: " if where else ""
        super().__init__(f"{at}{what} {name!r} is not a plain name ({problem}); allowed: a file "
                         "name without '/', '\\' or control characters, not starting with '.', "
                         "at most 200 bytes")


class OutsideFolder(MggError):
    """A path to be written that does not lie under its output or cache folder."""

    def __init__(self, path: object, folder: object) -> None:
        self.path, self.folder = path, folder
        super().__init__(f"refusing to write {path}: it is not under {folder}")


class MeshChanged(MeshError):
    """The mesh found for a shard's object is not the one the shard was made with."""

    def __init__(self, object_id: str, path: object, found: str, recorded: str, where: object) -> None:
        self.object_id, self.found, self.recorded = object_id, found, recorded
        super().__init__(f"object {object_id!r}: mesh {path} has content hash {found[:12]}, but "
                         f"{where} was made with {recorded[:12]}; restore that mesh, or pass "
                         "--allow-mesh-change (run.allow_mesh_change = true) to use this one")


class UnknownStage(UnknownName, ShardError):
    """A stage name that the shard schema does not have (``known``: its stages)."""

    what = "stage"


class SimulationError(MggError):
    """A scene that cannot be built or simulated."""


class OutputError(MggError):
    """An output folder that cannot be written (permissions, a read-only file system)."""

    def __init__(self, folder: object, reason: str) -> None:
        self.folder, self.reason = folder, reason
        super().__init__(f"cannot write to output folder {folder}: {reason}; choose another --out "
                         "or fix its permissions")


class DiskFull(OutputError):
    """The output disk is full (ENOSPC) or over quota; retrying does not help until space is freed."""

    def __init__(self, folder: object) -> None:
        self.folder, self.reason = folder, "disk full"
        MggError.__init__(self, f"disk full writing to {folder}; free space and run the same "
                                "command again to resume")


class RunLocked(MggError):
    """Another run (``holder``: its pid and host) holds the output folder's lock."""

    def __init__(self, folder: object, holder: str) -> None:
        self.folder, self.holder = folder, holder
        super().__init__(f"another mgg run ({holder}) is writing to {folder}; wait for it or "
                         "choose another --out")


class StopRequested(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run, raised by mgg's signal handler.

    A subclass, not ``KeyboardInterrupt`` itself: CPython ends a ``python -m`` process by SIGINT,
    whatever its exit status, once a bare ``KeyboardInterrupt`` has passed through code run from a
    string (``exec``, as dataclasses and lazy imports do), even one caught later; it counts the
    bare type only. Every ``except KeyboardInterrupt`` still catches this one.
    """


class RunInterrupted(MggError):
    """The run stopped on Ctrl-C or SIGTERM; run the same command again to resume."""

    def __init__(self, folder: object) -> None:
        self.folder = folder
        super().__init__(f"interrupted; the complete shards in {folder} are kept")


class WorkerLost(MggError, RuntimeError):
    """A Ray worker or node died on every one of Ray's own tries: not tried again by mgg."""


def suggest(name: str, choices: Iterable[str]) -> str:
    """' (did you mean X?)' for the closest choice, or '' if none is close."""
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
