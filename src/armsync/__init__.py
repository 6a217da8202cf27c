"""armsync: operational-space leader-follower synchronization through a virtual manipulator.

The names below are imported when first used (PEP 562), so that ``import armsync``, which
``python -m armsync`` and the ``armsync`` command do first, costs nothing: the command's
entry point (:mod:`armsync.entry`) then handles a Ctrl-C during the heavy imports.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from typing import TYPE_CHECKING, Any

from armsync._version import __version__
from armsync.moved import install

install()  # the module paths before the layout of folders, for one release

if TYPE_CHECKING:
    from armsync.analysis.metrics import compute_metrics
    from armsync.config.files import load_scenario, scenario_names
    from armsync.config.scenario import Scenario
    from armsync.engines.simulator import simulate
    from armsync.models import ArmModel, Planar2
    from armsync.outputs.run_dir import save_result
    from armsync.results.load import load_result
    from armsync.results.result import Result

#: Where each public name lives.
_HOMES = {"compute_metrics": "armsync.analysis.metrics", "Scenario": "armsync.config.scenario",
          "ArmModel": "armsync.models", "Planar2": "armsync.models",
          "save_result": "armsync.outputs.run_dir", "Result": "armsync.results.result",
          "load_result": "armsync.results.load", "load_scenario": "armsync.config.files",
          "scenario_names": "armsync.config.files", "simulate": "armsync.engines.simulator"}

__all__ = ["ArmModel", "Planar2", "Result", "Scenario", "__version__", "compute_metrics",
           "load_result", "load_scenario", "save_result", "scenario_names", "simulate"]


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'armsync' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value
