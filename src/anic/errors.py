"""The errors anic raises on bad input. Every message is one line that names what to change.

- :class:`ConfigError`: a scenario key's value (``environment.K_e``, ``initial.q``, ...) is invalid,
  or the key does not exist. ``err.key`` is the dotted key, ``err.problem`` the rest.
- :class:`ArgumentError`: an argument of a command or function, not a scenario key: a CLI flag
  (``--runs``, ``--out``), a keyword of the Python API, a runtime input such as the ``q`` handed to
  :meth:`anic.RealtimeController.step`. ``err.name`` names it.
- :class:`RobotModelError`: a robot model fails a property of :func:`anic.check_robot`
  (M(q) symmetric positive definite, Ṁ − 2C skew, J = ∂fk/∂q, ...). ``err.property`` names it.
- :class:`UnsupportedPrimitive`: the C emitter (``anic export``, ``backend="c"``) met a JAX primitive
  it does not write; ``err.primitive`` names it.
- :class:`StudyDirError`: a study or tuning directory (``--out``) cannot be used: a file, a
  different study, unreadable or not empty. ``err.path`` is the directory.

All derive from :class:`AnicError` (and :class:`ValueError`), so ``except anic.AnicError`` catches
any of them; the ``anic`` command prints one line and exits with status 2 for each.
"""

from __future__ import annotations

__all__ = ["AnicError", "ArgumentError", "ConfigError", "RobotModelError", "StudyDirError", "UnsupportedPrimitive", "one_line"]


def one_line(text: str) -> str:
    """``text`` with line breaks and other control characters escaped (a key or value may hold them)."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


class AnicError(ValueError):
    """Base class of anic's input errors; ``str(err)`` is one line."""


class ConfigError(AnicError):
    """A scenario key is unknown or its value is invalid: ``key`` (dotted) and ``problem``."""

    def __init__(self, key: str, problem: str):
        self.key = key
        self.problem = problem
        super().__init__(one_line(f"`{key}`: {problem}" if key else problem))


class ArgumentError(AnicError):
    """An argument that is not a scenario key is invalid: ``name`` (a CLI flag such as ``--runs``,
    a keyword, an input) and ``problem``."""

    def __init__(self, name: str, problem: str):
        self.name = name
        self.problem = problem
        super().__init__(one_line(f"`{name}`: {problem}" if name else problem))


class RobotModelError(AnicError):
    """A robot model fails one of :func:`anic.check_robot`'s properties (``property`` names it)."""

    def __init__(self, property: str, problem: str):
        self.property = property
        self.problem = problem
        super().__init__(one_line(f"robot model: {property}: {problem}"))


class StudyDirError(AnicError):
    """A study directory cannot be used (``path``); the message says why and what to do."""

    def __init__(self, path: str, problem: str):
        self.path = path
        self.problem = problem
        super().__init__(one_line(f"`--out` {path!r}: {problem}"))


class UnsupportedPrimitive(AnicError):
    """The jaxpr holds a primitive (or a form of one) that the C emitter does not know."""

    def __init__(self, name: str, problem: str = ""):
        self.primitive = name
        super().__init__(
            f"C emitter: primitive `{name}` is not supported{': ' + problem if problem else ''}; "
            "write the step without it or add it to anic.codegen.emit"
        )
