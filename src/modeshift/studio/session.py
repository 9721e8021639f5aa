"""What the page's values mean: overrides, the scenario they give, and the run line that reproduces the view.

These are plain functions of plain values, so that they are tested without a
browser: the page keeps the text of each control, and everything it draws or
hands out comes from :func:`overrides_from_texts`, :func:`scenario_for` and
:func:`run_lines`.
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

__all__ = ["Setup", "overrides_from_texts", "scenario_for", "set_args", "run_lines", "error_line",
           "check_strategies"]


@dataclass(frozen=True)
class Setup:
    """What the studio was started with: the base scenario and the strategies first drawn.

    Attributes
    ----------
    scenario : str
        Shipped scenario name or TOML path, as given to ``--scenario`` (never from the page).
    controllers : tuple of str
        Strategies drawn side by side (1 to 3).
    """

    scenario: str
    controllers: tuple[str, ...]


def error_line(exc: BaseException) -> str:
    """The one line the command line prints for bad input: ``error: <message>``.

    Parameters
    ----------
    exc : InputError
        The error.
    """
    return f"error: {exc}"


def check_strategies(names: Sequence[str], option: str = "--controller") -> tuple[str, ...]:
    """Validate 1 to 3 distinct registered strategy names.

    Parameters
    ----------
    names : sequence of str
        Strategy names.
    option : str
        How messages name the option.

    Returns
    -------
    tuple of str

    Raises
    ------
    InputError
        An unknown name, a repeated one, none, or more than three.
    """
    from ..control import STRATEGIES
    from .controls import MAX_STRATEGIES

    names = tuple(names)
    for n in names:
        if n not in STRATEGIES:
            raise InputError(f"{option}: got {n!r}; allowed: {', '.join(STRATEGIES)}", field=option)
    if not names or len(names) > MAX_STRATEGIES or len(set(names)) != len(names):
        raise InputError(f"{option}: got {len(names)} strategies ({', '.join(names) or 'none'}); allowed: 1 to "
                         f"{MAX_STRATEGIES} different strategies", field=option)
    return names


def overrides_from_texts(base: Any, texts: Mapping[str, str]) -> dict[str, Any]:
    """The overrides the page's text boxes stand for: each read as a ``--set`` value, kept where it changes the base.

    Parameters
    ----------
    base : Scenario
        The base scenario.
    texts : mapping of str to str
        Dotted name to the text of its control.

    Returns
    -------
    dict
        Dotted name to the value read (as ``--set key=text`` reads it), for every value
        that differs from the base's.  The values are not checked against their ranges
        here (:func:`scenario_for` does, with the command line's message).

    Raises
    ------
    InputError
        A text that is empty.
    """
    from ..scenario import parse_set

    out: dict[str, Any] = {}
    for key, text in texts.items():
        text = str(text).strip()
        if not text:
            raise InputError(f"{key}: got ''; allowed: a value (the text box is empty)", field=key)
        value = parse_set([f"{key}={text}"])[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value == base.get(key):
            continue
        out[key] = value
    return out


def scenario_for(setup: Setup, overrides: Mapping[str, Any]) -> Any:
    """The scenario with the page's overrides, validated exactly as ``modeshift run --set`` does.

    Parameters
    ----------
    setup : Setup
        The base scenario.
    overrides : mapping
        Dotted name to value.

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        The same one-line error as ``modeshift run --scenario S --set ...``.
    """
    from ..scenario import load_scenario

    return load_scenario(setup.scenario, dict(overrides))


def set_args(scenario: Any, overrides: Mapping[str, Any]) -> list[str]:
    """``key=value`` for each override, the value as the validated scenario holds it (exact, TOML).

    Parameters
    ----------
    scenario : Scenario
        The validated scenario (its values are what the run used).
    overrides : mapping
        The names set.
    """
    from ..scenario.model import toml_value

    return [f"{k}={toml_value(scenario.get(k))}" for k in overrides]


def run_lines(setup: Setup, scenario: Any, overrides: Mapping[str, Any], controllers: Sequence[str],
              fmt: str | None = None) -> list[str]:
    """The ``modeshift run`` lines that reproduce the view, one per strategy drawn.

    Parameters
    ----------
    setup : Setup
        The base scenario.
    scenario : Scenario
        The validated scenario of the view.
    overrides : mapping
        The names set on the page.
    controllers : sequence of str
        The strategies drawn.
    fmt : str, optional
        Add ``--format fmt``.

    Returns
    -------
    list of str
        Shell-quoted command lines.

    Examples
    --------
    >>> from modeshift.scenario import load_scenario
    >>> s = Setup("paper-2014", ("paper-mpc",))
    >>> run_lines(s, load_scenario("paper-2014", {"controller.r_w2": 10}), {"controller.r_w2": 10}, ["paper-mpc"])
    ['modeshift run --scenario paper-2014 --controller paper-mpc --set controller.r_w2=10.0']
    """
    sets = set_args(scenario, overrides)
    out = []
    for c in controllers:
        words = ["modeshift", "run", "--scenario", setup.scenario, "--controller", c]
        for s in sets:
            words += ["--set", s]
        if fmt is not None:
            words += ["--format", fmt]
        out.append(shlex.join(words))
    return out
