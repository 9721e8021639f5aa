"""The sections of fields the laws own: entered into the scenario's tables by the laws' registry.

A law declares its section in its spec (:class:`modeshift.control.lawspec.LawSpec`); the registry
(:mod:`modeshift.control.registry`) enters it here when ``modeshift.control`` is imported (``import modeshift``
does), so that the scenario knows the control layer's sections without importing it.
"""

from __future__ import annotations

import dataclasses

from .fields import DEFAULTS, SECTIONS, SPECS, _defaults, specs_of_sections

__all__ = ["LAW_SECTIONS", "register_section"]

LAW_SECTIONS: dict[str, str] = {}
"""The sections the laws own: section -> the law's name (:class:`modeshift.control.lawspec.LawSpec`)."""

_TRAILING = ("cycle",)
"""The scenario's sections that stay after the laws' (a file's and ``modeshift params``' order)."""


def register_section(section: str, fields: type, owner: str) -> None:
    """Enter a law's section of fields: its values become scenario values (files, ``--set``, ``params``, checks).

    The registry (:mod:`modeshift.control.registry`) calls this for every law spec with fields, in table order,
    when ``modeshift.control`` is imported (``import modeshift`` does); entering the same section again for the
    same law is a no-op.  :data:`SECTIONS`, :data:`SPECS` and :data:`DEFAULTS` are updated in place.

    Parameters
    ----------
    section : str
        The section's name (``[section]`` in a file).
    fields : type
        Its frozen dataclass of fields, each with a default.
    owner : str
        The law's name.

    Raises
    ------
    ValueError
        A name taken by another section, not an identifier, or a field without a default.
    """
    if LAW_SECTIONS.get(section) == owner and SECTIONS.get(section) is fields:
        return
    if section in SECTIONS or not section.isidentifier() or not section.islower():
        raise ValueError(f"law {owner}: section {section!r}: allowed: a lower-case name no other section has "
                         f"(taken: {', '.join(SECTIONS)})")
    for f in dataclasses.fields(fields):
        if f.default is dataclasses.MISSING:
            raise ValueError(f"law {owner}: {section}.{f.name}: allowed: a field with a default")
    items = list(SECTIONS.items())
    at = next((i for i, (name, _) in enumerate(items) if name in _TRAILING), len(items))
    items.insert(at, (section, fields))
    SECTIONS.clear()
    SECTIONS.update(items)
    LAW_SECTIONS[section] = owner
    SPECS.clear()
    SPECS.update(specs_of_sections())
    DEFAULTS.clear()
    DEFAULTS.update(_defaults())
