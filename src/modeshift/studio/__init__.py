"""``modeshift studio``: tune a transition live in the browser, strategies side by side.

A local Panel/Bokeh server (:mod:`.server`) draws one page per browser session
(:mod:`.page`, :mod:`.plots`).  Everything the page does goes through plain
functions tested without a browser: the controls (:mod:`.controls`, from the
field specs of ``modeshift params``), the values to overrides and the run line
(:mod:`.session`), the runs and the metrics table (:mod:`.results`), the
Monte Carlo (:mod:`.montecarlo`) and the files handed out (:mod:`.takeaway`).
See ``docs/studio.md``.
"""

from __future__ import annotations

__all__: list[str] = []  # the modules are imported by name (the command line imports only .command)
