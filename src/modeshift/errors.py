"""Errors shared by every layer: bad input and numerical failure.

Bad input (a scenario file, a ``--set`` value, a sweep file, an option) raises
:class:`InputError`.  Its message is one line, ``<field>: got <value>; allowed:
<what>``, and :attr:`InputError.field` carries the dotted name of the field (or
the option, such as ``--out``) so that the command line can name it and exit
with code 2.  A run that fails numerically raises (or reports)
:class:`SimulationError`.
"""

from __future__ import annotations

__all__ = ["InputError", "ScenarioError", "SimulationError", "DependencyError"]


class InputError(ValueError):
    """Bad input; the message is one line that names the field and what is allowed.

    Parameters
    ----------
    message : str
        One line, by convention ``"<field>: got ...; allowed: ..."``.
    field : str, optional
        Dotted name of the field (``vehicle.mass_kg``) or the option (``--out``);
        by default the text before the first ``": "`` of the message.

    Examples
    --------
    >>> e = InputError("vehicle.mass_kg: got -1; allowed: a finite number > 0 [kg]")
    >>> e.field
    'vehicle.mass_kg'
    """

    def __init__(self, message: str, *, field: str | None = None):
        message = " ".join(str(message).split())  # one line, whatever the caller built
        super().__init__(message)
        if field is None:
            head, sep, _ = message.partition(": ")
            field = head if sep and " " not in head.strip() else None
        self.field = field


class ScenarioError(InputError):
    """A scenario value, scenario file or override is invalid (message is one line)."""


class SimulationError(RuntimeError):
    """A run failed numerically (a non-finite or absurd command, a non-finite or overflowing state, or an
    exhausted event budget; :mod:`modeshift.scenario.limits`)."""


class DependencyError(RuntimeError):
    """An installed package cannot be used (another version than the one supported); one line saying what to do."""
