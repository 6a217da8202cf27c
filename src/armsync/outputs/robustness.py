"""The files of the robustness study: its table as Markdown and its figure.

The study itself (the table of a model-error sweep, where each law breaks) is a pure
function of the sweep's rows: :mod:`armsync.analysis.robustness`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from armsync.analysis.robustness import is_model_error_sweep, markdown, robustness_table
from armsync.atomic import write_text_atomic
from armsync.outputs.plots import robustness_figure, save_figure


def write_study(name: str, base_raw: dict[str, Any], rows: Sequence[dict[str, Any]],
                out: Path) -> None:
    """``out/robustness.md`` and ``out/robustness.png`` of a sweep over the model error."""
    if not is_model_error_sweep(rows):
        return
    table = robustness_table(rows, base_raw)
    write_text_atomic(out / "robustness.md", f"# {name}: sync error against the controller's "
                      f"model error\n\n{markdown(table)}")
    save_figure(robustness_figure(table, f"{name}: sync error vs model error"),
                out / "robustness.png")
