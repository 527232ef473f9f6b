"""One registry per kind of block: the names a scenario may choose, and how each is built.

``controller.kind`` picks an entry of :data:`CONTROLLERS`, which names its observer (an entry of
:data:`OBSERVERS`); ``controller.force_law`` picks the ANIC's contact law from :data:`FORCE_LAWS`;
``environment.model`` picks an entry of :data:`ENVIRONMENTS`. Everything that
lists them — the schema's choices, ``anic tune --controller``, the entries of ``anic compare``,
the default search space of ``anic tune`` — reads these registries, so a block registered once is
known everywhere (the model is Gymnasium's ``registration.py``: ``register``, a lookup with a
did-you-mean). The built-in blocks are registered in :mod:`anic.scenario.blocks`.

A registration declares the scenario keys its factory may read (``reads``: exact keys or prefixes
ending in ``.``); the factory gets them through a :class:`Keys` view that refuses any other key, so
that what a block may know is written down once. A controller is told the nominal plant only: no
registration may read ``plant.actual.*`` or the actual environment (``environment.*``), and a test
checks it. A registration may also declare new scenario keys (``fields``), which join
:data:`anic.scenario.schema.SCHEMA`: a new block is one file and its registration.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from ..errors import ConfigError

__all__ = [
    "CONTROLLERS",
    "ENVIRONMENTS",
    "FORCE_LAWS",
    "OBSERVERS",
    "ControllerEntry",
    "EnvironmentEntry",
    "ForceLawEntry",
    "Keys",
    "ObserverEntry",
    "Registry",
]


class Keys(Mapping[str, Any]):
    """A read-only view of a resolved scenario that holds only the keys a registration declared
    (``reads``: exact keys, or prefixes ending in ``.``). Reading any other key is a bug of the
    factory, reported as such."""

    def __init__(self, cfg: Mapping[str, Any], reads: tuple[str, ...], owner: str):
        self._cfg, self._reads, self._owner = cfg, reads, owner

    def allows(self, key: str) -> bool:
        return any(key == r or (r.endswith(".") and key.startswith(r)) for r in self._reads)

    def __getitem__(self, key: str) -> Any:
        if not self.allows(key):
            raise KeyError(
                f"{self._owner} reads {key!r}, which its registration does not declare in `reads` "
                f"({', '.join(self._reads)}); add it there if the block may know it"
            )
        return self._cfg[key]

    def view(self, reads: tuple[str, ...], owner: str) -> Keys:
        """The same scenario as a sub-block sees it (the ANIC's contact law): only the keys *its*
        registration declares."""
        return Keys(self._cfg, reads, owner)

    def __iter__(self) -> Iterator[str]:
        return (k for k in self._cfg if self.allows(k))

    def __len__(self) -> int:
        return sum(1 for _ in self)


@dataclass(frozen=True)
class ControllerEntry:
    """A closed-loop controller: ``make(nominal, keys, **ablation) -> controller block``.

    ``observer`` names the :data:`OBSERVERS` entry that feeds it; ``measured_current`` gives it the
    measured armature current (a current sensor) instead of the observer's x̂3; ``tune`` is its
    default search space (``anic tune``, docs/tuning.md); ``doc`` the one line ``anic compare``
    prints for it."""

    name: str
    doc: str
    make: Callable[..., Any]
    reads: tuple[str, ...]
    observer: str
    measured_current: bool = False
    tune: tuple[str, ...] = ()
    fields: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ObserverEntry:
    """A state observer: ``make(nominal, keys, **ablation) -> observer block``; ``tune`` adds to the
    default search space of every controller it feeds."""

    name: str
    doc: str
    make: Callable[..., Any]
    reads: tuple[str, ...]
    tune: tuple[str, ...] = ()
    fields: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class EnvironmentEntry:
    """A contact model: ``make(keys) -> environment block`` (the actual surface the plant touches,
    in the wall's frame)."""

    name: str
    doc: str
    make: Callable[..., Any]
    reads: tuple[str, ...]
    fields: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ForceLawEntry:
    """A contact law of the ANIC (:class:`anic.control.controller.ContactLaw`): ``make(keys) -> law block``.
    ``doc`` is the line ``anic compare`` prints for its entry ``law_<name>``."""

    name: str
    doc: str
    make: Callable[..., Any]
    reads: tuple[str, ...]
    fields: Mapping[str, Any] = field(default_factory=dict)


E = TypeVar("E", ControllerEntry, ObserverEntry, EnvironmentEntry, ForceLawEntry)


class Registry(Generic[E]):
    """Named entries of one kind of block, in registration order."""

    def __init__(self, kind: str, key: str):
        self.kind, self.key = kind, key  # e.g. "controller", "controller.kind"
        self._entries: dict[str, E] = {}
        self._on_register: list[Callable[[E], None]] = []
        self._on_unregister: list[Callable[[E], None]] = []

    def register(self, entry: E) -> E:
        """Add ``entry``; a name may be registered once (:meth:`unregister` first to replace it)."""
        if entry.name in self._entries:
            raise ValueError(f"a {self.kind} named {entry.name!r} is already registered")
        for hook in self._on_register:
            hook(entry)
        self._entries[entry.name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove ``name`` (a test's toy block, for instance), and the keys it declared."""
        entry = self._entries.pop(name, None)
        if entry is not None:
            for hook in self._on_unregister:
                hook(entry)

    def on_register(self, added: Callable[[E], None], removed: Callable[[E], None] | None = None) -> None:
        """Call ``added(entry)`` before each registration (it may refuse it by raising) and
        ``removed(entry)`` after each :meth:`unregister`."""
        self._on_register.append(added)
        if removed is not None:
            self._on_unregister.append(removed)

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def items(self):
        return self._entries.items()

    def problem(self, name: object) -> str | None:
        """None if ``name`` is registered, else the one-line problem (with a did-you-mean)."""
        if isinstance(name, str) and name in self._entries:
            return None
        hint = difflib.get_close_matches(str(name), self._entries, n=1, cutoff=0.6)
        extra = f" (did you mean {hint[0]!r}?)" if hint else ""
        return f"unknown {self.kind} {name!r}{extra}; registered: {', '.join(self._entries)}"

    def __getitem__(self, name: str) -> E:
        why = self.problem(name)
        if why:
            raise ConfigError(self.key, why)
        return self._entries[name]


#: ``controller.kind`` -> :class:`ControllerEntry`
CONTROLLERS: Registry[ControllerEntry] = Registry("controller", "controller.kind")
#: observer name -> :class:`ObserverEntry` (a controller entry names its observer)
OBSERVERS: Registry[ObserverEntry] = Registry("observer", "controller.kind")
#: ``controller.force_law`` -> :class:`ForceLawEntry` (the ANIC's normal-force channel)
FORCE_LAWS: Registry[ForceLawEntry] = Registry("contact law", "controller.force_law")
#: ``environment.model`` -> :class:`EnvironmentEntry`
ENVIRONMENTS: Registry[EnvironmentEntry] = Registry("environment model", "environment.model")
