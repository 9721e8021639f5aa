"""``modeshift gains``: the unconstrained MPC's matrices with the names and units of their rows and columns.

The law, eq. (30) applied with a receding horizon, is ``Δu(k) = −Kx x(k) + Kr r(k)`` with
``Δu = [ΔT_m, ΔT_c, ΔT_e]`` (N m), ``x = [Δω_m, Δω_e, ω_m, ω_e]`` (rad/s) and
``r = [ω_ref, ω_ref]`` (rad/s, the reference model's speed (27) as the set-point of ω_m and, second, of
ω_e; the columns of ``Kr`` are named ``omega_m_ref_rad_s`` and ``omega_e_ref_rad_s`` after them),
so ``Kx`` and ``Kr`` are in N m per rad/s.  The design model behind them is
``x(k+1) = A x(k) + B Δu(k)``, its predictions ``Y = F x(k) + Φ ΔU`` over ``N_p`` samples with
``N_c`` increments.
"""

from __future__ import annotations

from typing import Any

from rich.console import Console

__all__ = ["gain_labels", "render_gains", "LAW"]

LAW = "Δu(k) = −Kx x(k) + Kr r(k)"
"""The control law the gains implement."""

_DU = ["dT_m_Nm", "dT_c_Nm", "dT_e_Nm"]
_X = ["domega_m_rad_s", "domega_e_rad_s", "omega_m_rad_s", "omega_e_rad_s"]
_R = ["omega_m_ref_rad_s", "omega_e_ref_rad_s"]
_Y = ["omega_m_rad_s", "omega_e_rad_s"]

_PRETTY = {
    "dT_m_Nm": "ΔT_m [N m]",
    "dT_c_Nm": "ΔT_c [N m]",
    "dT_e_Nm": "ΔT_e [N m]",
    "domega_m_rad_s": "Δω_m [rad/s]",
    "domega_e_rad_s": "Δω_e [rad/s]",
    "omega_m_rad_s": "ω_m [rad/s]",
    "omega_e_rad_s": "ω_e [rad/s]",
    "omega_m_ref_rad_s": "r_1 = ω_ref, set-point of ω_m [rad/s]",
    "omega_e_ref_rad_s": "r_2 = ω_ref, set-point of ω_e [rad/s]",
}


def gain_labels(n_p: int, n_c: int) -> dict[str, dict[str, Any]]:
    """Names of the rows and columns of every matrix of :func:`modeshift.gains`, and their units.

    Names are SI with the unit in the name, as everywhere in modeshift; a name with ``(k+i)``
    is the value ``i`` samples ahead.

    Parameters
    ----------
    n_p : int
        Prediction horizon ``controller.N_p`` (rows of ``F`` and ``Φ``: 2 per sample).
    n_c : int
        Control horizon ``controller.N_c`` (columns of ``Φ``: 3 per increment).

    Returns
    -------
    dict
        ``{"rows": {matrix: [name, ...]}, "columns": {...}, "units": {matrix: unit}}``.

    Examples
    --------
    >>> lab = gain_labels(3, 1)
    >>> lab["rows"]["Kx"], lab["units"]["Kx"]
    (['dT_m_Nm', 'dT_c_Nm', 'dT_e_Nm'], 'N m/(rad/s)')
    >>> len(lab["rows"]["F"]), len(lab["columns"]["Phi"])
    (6, 3)
    """
    y_rows = [f"{n}(k+{i})" for i in range(1, n_p + 1) for n in _Y]
    x_next = [f"{n}(k+1)" for n in _X]
    du_cols = [f"{n}(k)" if j == 0 else f"{n}(k+{j})" for j in range(n_c) for n in _DU]
    return {
        "rows": {"Kx": list(_DU), "Kr": list(_DU), "A": x_next, "B": x_next, "F": y_rows, "Phi": y_rows},
        "columns": {"Kx": list(_X), "Kr": list(_R), "A": list(_X), "B": list(_DU), "F": list(_X), "Phi": du_cols},
        "units": {"Kx": "N m/(rad/s)", "Kr": "N m/(rad/s)", "A": "1", "B": "(rad/s)/(N m)", "F": "1",
                  "Phi": "(rad/s)/(N m)"},
    }


def render_gains(g: dict[str, list[list[float]]], console: Console) -> None:
    """Print ``Kx`` and ``Kr`` as labelled tables with the law and the units in the titles.

    Parameters
    ----------
    g : dict
        Matrices as nested lists (``Kx`` 3x4, ``Kr`` 3x2).
    console : rich.console.Console
        Where to print.
    """
    from .tables import Col, fitted_tables

    lab = gain_labels(1, 1)
    for name in ("Kx", "Kr"):
        rows, cols = lab["rows"][name], lab["columns"][name]
        heads = [Col("", numeric=False), *(Col(_PRETTY[c]) for c in cols)]
        cells = [[_PRETTY[rname], *(f"{x:.6e}" for x in row)] for rname, row in zip(rows, g[name], strict=True)]
        for t in fitted_tables(f"{name} of {LAW} [N m per rad/s]", heads, cells, console.width):
            console.print(t)
    console.print(
        "x(k) = [Δω_m, Δω_e, ω_m, ω_e]: speed increments over the last sample and speeds of motor and engine; "
        "r(k) = [r_1, r_2] = [ω_ref, ω_ref]: the reference model's speed (eq. (27)) as the set-point of ω_m (r_1) "
        "and of ω_e (r_2), one Kr column each; "
        "Δu(k) = [ΔT_m, ΔT_c, ΔT_e]: the torque increments applied at sample k. "
        "--format json adds A, B, F and Phi of the design model.",
        highlight=False,
        markup=False,
    )
