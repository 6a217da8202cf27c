"""The colours of every figure: one arm, one colour, in the animation, the PNGs and the report.

Hex strings, which matplotlib and plotly both read. The arm colours are matplotlib's
``tab:blue``, ``tab:purple`` and ``tab:red``; the component colours are its default cycle
(``C0``, ``C1``, ``C2``), so that Figure 2 and its interactive copy in the report match.
"""

from __future__ import annotations

#: The leader (x_m, q_m, tau_m).
LEADER = "#1f77b4"
#: The virtual manipulator (x_v, q_v), drawn as a ghost in the animation.
VIRTUAL = "#9467bd"
#: The follower (x, q, tau).
FOLLOWER = "#d62728"
#: The desired path x_d of the leader.
PATH = "#737373"

#: Colour of each arm by its position signal's name.
ARM_COLORS = {"x_d": PATH, "x_m": LEADER, "x_v": VIRTUAL, "x": FOLLOWER}

#: Components of an error vector (x, y, z or the angles), in order.
COMPONENTS = ("#1f77b4", "#ff7f0e", "#2ca02c")

#: Outcome of a run or a sweep point: ``Result.status``, or ``failed`` (no result).
STATUS_COLORS = {"ok": "#2ca02c", "singular": "#ff7f0e", "diverged": "#d62728",
                 "failed": "#7f7f7f"}
