"""Exception hierarchy of trimopt.

``ModelError`` is raised for bad user input (model, case or sweep files, arguments); it names the
file and the key (or line) at fault. ``TrimError`` signals a trim that cannot be set up or continued
for reasons other than bad input. ``CouplingError`` is raised by loads providers (FSI loop, external
programs) that fail; the trim solvers catch it and return a failed ``TrimResult`` with the history kept.
A trim that simply does not converge is *not* an exception: it is a ``TrimResult`` with ``success=False``.
``TrimoptWarning`` (a ``UserWarning``) flags input that is accepted but probably wrong (an angle in
radians above 90°, a model used outside its stated range, more targets than inputs); the command
line prints it as ``trimopt: warning: …`` on stderr.
"""

from __future__ import annotations


class TrimoptError(Exception):
    """Base class of every error raised by trimopt."""


class ModelError(TrimoptError, ValueError):
    """Invalid user input: a model/case file, a key, a value or an argument.

    Parameters
    ----------
    message : str
        What is wrong and what is expected.
    file : str or path-like, optional
        The file the value came from.
    key : str, optional
        Dotted key (``"mass.inertia.Ixx"``) or line reference (``"line 12"``) of the value.
    """

    def __init__(self, message: str, file=None, key: str | None = None):
        self.file = None if file is None else str(file)
        self.key = key
        where = []
        if self.file:
            where.append(self.file)
        if key:
            where.append(f"key '{key}'" if not str(key).startswith("line") else str(key))
        prefix = ": ".join([", ".join(where)]) + ": " if where else ""
        super().__init__(prefix + message)
        self.detail = message


class TrimError(TrimoptError):
    """A trim problem that cannot be built or run (inconsistent names, no inputs …)."""


class CouplingError(TrimoptError):
    """A loads or structure provider failed (FSI loop diverged, external program crashed …).

    ``history``: the coupling iterations made before the failure (the FSI loop's
    ``CouplingIteration`` rows; empty when the provider has none).
    """

    def __init__(self, message: str = "", history=()):
        super().__init__(message)
        self.history = tuple(history)


class TrimoptWarning(UserWarning):
    """Input accepted but probably not meant (see the module docstring); names the file and key."""

    def __init__(self, message: str, file=None, key: str | None = None):
        where = ", ".join(w for w in (None if file is None else str(file),
                                      None if key is None else f"key '{key}'") if w)
        super().__init__(f"{where}: {message}" if where else message)
