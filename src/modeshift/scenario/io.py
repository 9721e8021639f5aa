"""Reading scenarios: shipped names and TOML files, ``extends`` chains and ``--set`` overrides.

Names and paths are told apart by their form, never by trying both:

* a **path** ends in ``.toml``, contains a path separator or is a
  :class:`~pathlib.Path`; it must be an existing file.  A relative path is
  read from the working directory, or, in ``extends`` (and in an experiment or sweep
  file), from the folder of the file that names it.
* a **shipped name** is a plain name (no separator, no ``..``) of a scenario
  shipped with the package (:func:`list_scenarios`).
* a plain name that is no shipped name may still name an existing file (``my-car``
  without an extension).

Anything else is refused with the list of shipped names.  ``extends`` chains
are followed file by file; a cycle is reported with the chain.  Every problem
raises :class:`~modeshift.errors.ScenarioError` with one line.
"""

from __future__ import annotations

import functools
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import InputError, ScenarioError
from ..fileio import MAX_TEXT_INPUT_BYTES, describe_mode, read_input_bytes
from .fields import SECTIONS, SPECS, known_keys_hint, show_value
from .model import Scenario, build_scenario, check_name, name_from_stem

__all__ = ["load_scenario", "list_scenarios", "parse_set", "read_toml_file", "resolve_source", "Source",
           "load_scenario_sources", "MAX_EXTENDS_DEPTH"]

MAX_EXTENDS_DEPTH = 16
"""Longest ``extends`` chain (files after the first)."""

_SEPARATORS = ("/", "\\", os.sep) + ((os.altsep,) if os.altsep else ())


@dataclass(frozen=True)
class Source:
    """Where a scenario (or experiment) comes from: a shipped name or a file."""

    shipped: str | None = None
    """Shipped name, or None for a file."""
    path: Path | None = None
    """The file, or None for a shipped name."""

    @property
    def label(self) -> str:
        """How messages name it: the shipped name or the path."""
        return self.shipped if self.shipped is not None else str(self.path)

    @property
    def identity(self) -> str:
        """A key that is equal for the same source however it was named (for cycle detection)."""
        if self.shipped is not None:
            return "shipped:" + self.shipped
        assert self.path is not None
        try:
            return "file:" + str(self.path.resolve())
        except OSError:  # pragma: no cover - unresolvable path
            return "file:" + os.path.abspath(self.path)


def _looks_like_path(s: str) -> bool:
    return s.endswith(".toml") or any(sep in s for sep in _SEPARATORS) or s in (".", "..")


def _is_file(p: Path) -> bool:
    try:
        return p.is_file()
    except (OSError, ValueError):
        return False


def resolve_source(
    name_or_path: str | Path,
    *,
    what: str,
    shipped: list[str],
    relative_to: Path | None = None,
    paths_allowed: bool = True,
    asked_by: str | None = None,
) -> Source:
    """Tell a shipped name from a path and check that it exists.

    Parameters
    ----------
    name_or_path : str or Path
        What the user wrote.
    what : str
        Name of the field in messages (``scenario``, ``extends``, ``experiment``).
    shipped : list of str
        The shipped names.
    relative_to : Path, optional
        Folder a relative path is read from (default: the working directory).
    paths_allowed : bool
        False inside a shipped file: only shipped names may be named.
    asked_by : str, optional
        The file that names it, for the message.

    Returns
    -------
    Source

    Raises
    ------
    ScenarioError
        Neither an existing file nor a shipped name; the message lists the shipped names.
    """
    names = ", ".join(shipped)
    text = str(name_or_path)
    asks = f"{asked_by} asks for {show_value(text, 120)}: " if asked_by else ""
    if isinstance(name_or_path, Path) or _looks_like_path(text):
        raw = Path(name_or_path)
        if not paths_allowed:
            raise ScenarioError(f"{what}: {asks or 'got ' + show_value(text) + '; '}a shipped file can only name "
                                f"a shipped scenario; allowed: {names}", field=what)
        p = raw if (raw.is_absolute() or relative_to is None) else relative_to / raw
        if _is_file(p):
            return Source(path=p)
        state = _state(p)
        where = f" (a relative path is read from the folder of {asked_by})" if asked_by and not raw.is_absolute() \
            else ""
        raise ScenarioError(
            f"{what}: {asks}file {show_value(str(p), 120)} {state}{where}; allowed: an existing TOML file or a "
            f"shipped name ({names})", field=what)
    if text in shipped:
        return Source(shipped=text)
    if paths_allowed and text:
        p = Path(text) if relative_to is None else relative_to / text
        if _is_file(p):
            return Source(path=p)
    head = f"{asks}neither a shipped name nor a file" if asks else f"got {show_value(text)}"
    raise ScenarioError(
        f"{what}: {head}; allowed: a shipped name ({names}) or the path of a TOML file (ending in .toml)",
        field=what)


def _is_dir(p: Path) -> bool:
    try:
        return p.is_dir()
    except (OSError, ValueError):
        return False


def _state(p: Path) -> str:
    """Why ``p`` is not a file to read: a folder, something that is not a regular file, or nothing."""
    if _is_dir(p):
        return "is a folder"
    try:
        mode = p.stat().st_mode
    except (OSError, ValueError):
        return "not found"
    return f"is not a regular file (it is {describe_mode(mode)})"


def read_toml_file(path: Path, what: str) -> dict[str, Any]:
    """Read a TOML file: one-line errors for unreadable files, text that is not UTF-8 and invalid TOML.

    A UTF-8 byte-order mark at the start is accepted.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        Name of the field in messages (``scenario``, ``extends``, ``experiment``).

    Returns
    -------
    dict
        The TOML content.
    """
    try:
        raw = read_input_bytes(path, what, max_bytes=MAX_TEXT_INPUT_BYTES, what="a TOML file")
    except InputError as exc:
        raise ScenarioError(str(exc), field=what) from None
    return parse_toml_bytes(raw, str(path), what)


def parse_toml_bytes(raw: bytes, origin: str, what: str) -> dict[str, Any]:
    """Decode UTF-8 TOML bytes; one-line errors for bad bytes and bad TOML.

    Parameters
    ----------
    raw : bytes
        File content.
    origin : str
        The file's name, for the message.
    what : str
        Name of the field in messages.

    Returns
    -------
    dict
        The TOML content.
    """
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ScenarioError(
            f"{what}: {origin} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at line {line}, offset {exc.start}); "
            "allowed: a TOML file saved as UTF-8", field=what) from None
    try:
        return _fresh(_parsed(text)) if len(text) <= _KEPT_PARSE_CHARS else tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{what}: {origin} is not valid TOML: {exc}", field=what) from None
    except RecursionError:
        raise ScenarioError(f"{what}: {origin} is not valid TOML here: nested too deeply", field=what) from None


_KEPT_PARSE_CHARS = 1 << 20
"""Texts up to this length keep their parse: a suite or a sweep reads the same scenario file (and its ``extends``
chain) for every case, and parsing a shipped scenario takes longer than building it."""


@functools.lru_cache(maxsize=32)
def _parsed(text: str) -> dict[str, Any]:
    """``tomllib.loads(text)``, kept for the next read of the same text (never handed out: see :func:`_fresh`)."""
    return tomllib.loads(text)


def _fresh(value: Any) -> Any:
    """A copy of a parsed TOML value: new tables and arrays, the immutable leaves shared."""
    if isinstance(value, dict):
        return {k: _fresh(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_fresh(v) for v in value]
    return value


def _expect(val: Any, kind: type, key: str, origin: str, allowed: str) -> None:
    """Refuse a value of the wrong type, one line naming ``key``, the file and what is allowed."""
    if not isinstance(val, kind):
        raise ScenarioError(f"{key}: got {show_value(val)} (in {origin}); allowed: {allowed}", field=key)


def _flatten_toml(data: Mapping[str, Any], origin: str) -> tuple[dict[str, Any], dict[str, str], Any, Any]:
    flat: dict[str, Any] = {}
    prov: dict[str, str] = {}
    extends = name = None
    for top, val in data.items():
        if top == "name":
            name = val
            continue
        if top == "extends":
            _expect(val, str, "extends", origin, "a shipped scenario name or the path of a TOML file, as a string")
            extends = val
            continue
        if top == "provenance":
            _expect(val, dict, "provenance", origin, 'a table of dotted name = "source: reason"')
            for k, v in val.items():
                _expect(v, str, f"provenance.{k}", origin, 'a string "source: reason"')
            prov.update(val)
            continue
        if top not in SECTIONS:
            raise ScenarioError(
                f"{top}: unknown section ({origin}); allowed: name, extends, provenance, " + ", ".join(SECTIONS),
                field=top,
            )
        _expect(val, dict, top, origin, f"a table [{top}] of values")
        for k, v in val.items():
            key = f"{top}.{k}"
            if key not in SPECS:
                raise ScenarioError(f"{key}: unknown value ({origin}); allowed: {known_keys_hint(key)}", field=key)
            flat[key] = v
    return flat, prov, extends, name


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    root = resources.files("modeshift") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read(src: Source, what: str) -> dict[str, Any]:
    if src.path is not None:
        return read_toml_file(src.path, what)
    res = resources.files("modeshift") / "scenarios" / f"{src.shipped}.toml"
    return parse_toml_bytes(res.read_bytes(), f"{src.shipped}.toml", what)


def _default_name(src: Source) -> str:
    if src.shipped is not None:
        return src.shipped
    assert src.path is not None
    return name_from_stem(src.path.stem if src.path.name.endswith(".toml") else src.path.name)


def load_scenario_sources(
    name_or_path: str | Path,
) -> tuple[str, dict[str, Any], dict[str, str], dict[str, str]]:
    """Follow a scenario's ``extends`` chain; the raw (unchecked) values and where each comes from.

    A value a file sets replaces its parent's, and so does its provenance: the
    parent's provenance of a value the file changes without saying why is dropped.

    Parameters
    ----------
    name_or_path : str or Path
        Shipped name or file (see the module docstring).

    Returns
    -------
    tuple of (str, dict, dict, dict)
        The scenario's name, its raw values by dotted name, their provenance, and
        for each value the scenario (shipped name or file) that set it.
    """
    shipped = list_scenarios()
    src = resolve_source(name_or_path, what="scenario", shipped=shipped)
    chain: list[Source] = []
    layers = []
    what = "scenario"
    while True:
        if src.identity in {c.identity for c in chain}:
            loop = " -> ".join(c.label for c in [*chain, src])
            raise ScenarioError(f"extends: cycle {loop}; allowed: a chain that ends in a file without extends",
                                field="extends")
        if len(chain) > MAX_EXTENDS_DEPTH:
            raise ScenarioError(f"extends: chain longer than {MAX_EXTENDS_DEPTH} files from {chain[0].label}; "
                                "allowed: a shorter chain", field="extends")
        chain.append(src)
        data = _read(src, what)
        flat, prov, extends, name = _flatten_toml(data, src.label)
        layers.append((flat, prov))
        if len(chain) == 1:
            top_name = check_name(name, f"name (in {src.label})") if name is not None else _default_name(src)
        if extends is None:
            break
        src = resolve_source(
            extends, what="extends", shipped=shipped,
            relative_to=src.path.parent if src.path is not None else None,
            paths_allowed=src.path is not None, asked_by=src.label,
        )
        what = "extends"
    merged: dict[str, Any] = {}
    merged_prov: dict[str, str] = {}
    origin: dict[str, str] = {}
    for (flat, prov), s in zip(reversed(layers), reversed(chain), strict=True):
        for k in flat:
            merged_prov.pop(k, None)  # the parent's reason no longer applies to a changed value
            origin[k] = s.label
        merged.update(flat)
        merged_prov.update(prov)
    return top_name, merged, merged_prov, origin


def load_scenario(
    name_or_path: str | Path = "paper-2014", overrides: Mapping[str, Any] | None = None, **kw: Any
) -> Scenario:
    """Load a shipped scenario by name or a TOML file by path, with overrides.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped scenario name (see :func:`list_scenarios`) or a path to a TOML
        file (ending in ``.toml``, or with a folder in it, or an existing file).
        A file may start with ``extends = "paper-2014"`` and give only the values
        it changes; a relative path in ``extends`` is read from the folder of the
        file that names it.
    overrides : mapping, optional
        Dotted names to values, e.g. ``{"controller.r_w2": 10}``.
    **kw
        More overrides with ``__`` for the dot, e.g. ``road__f_r=0.04``.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unknown or missing value, value out of range, NaN, bad file, bad name.

    Examples
    --------
    >>> import modeshift
    >>> sc = modeshift.load_scenario("paper-2014", road__f_r=0.04)
    >>> sc.road.f_r
    0.04
    """
    name, flat, prov, _ = load_scenario_sources(name_or_path)
    merged = dict(overrides or {})
    for k, v in kw.items():
        merged[k.replace("__", ".")] = v
    for k, v in merged.items():
        if k not in SPECS:
            raise ScenarioError(f"{k}: unknown value; allowed: {known_keys_hint(k)}")
        flat[k] = v
    return build_scenario(name, flat, prov)


def parse_set(items: Iterable[str]) -> dict[str, Any]:
    """Parse ``--set section.key=value`` strings into a dict of overrides.

    The value is read as a TOML value (``4``, ``0.02``, ``true``, ``"mode3_entry"``);
    anything that is not valid TOML is taken as a bare string (and then refused
    by a numeric field).

    Parameters
    ----------
    items : iterable of str
        ``section.key=value`` strings.

    Returns
    -------
    dict of str to object

    Raises
    ------
    ScenarioError
        No ``=`` or an unknown name.
    """
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ScenarioError(f"--set {show_value(item)}: expected section.key=value (modeshift params lists the "
                                "names)", field=item.strip() or "--set")
        key, raw = item.split("=", 1)
        key, raw = key.strip(), raw.strip()
        if key not in SPECS:
            raise ScenarioError(f"--set {key}: unknown value; allowed: {known_keys_hint(key)}", field=key)
        if "\n" in raw or "\r" in raw:
            value: Any = raw
        else:
            try:
                value = tomllib.loads(f"v = {raw}")["v"]
            except (tomllib.TOMLDecodeError, RecursionError):
                value = raw
        out[key] = value
    return out
