"""The module paths of armsync 0.x before the layout of folders, importable for one release.

``import armsync.simulator`` (and every path in :data:`MOVED`) still works: it imports
the module at its new home and warns (``DeprecationWarning``) once. The old name and the
new one are the same module object, so attributes set on one are seen through the other.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

#: Old module path -> new module path. Removed in the release after next.
MOVED = {
    "armsync.analysis.comparison": "armsync.studies.comparison",
    "armsync.analysis.gain_sweep": "armsync.studies.gain_sweep",
    "armsync.analysis.stability": "armsync.studies.stability",
    "armsync.animate": "armsync.outputs.animate",
    "armsync.animate_freeze": "armsync.outputs.animate_freeze",
    "armsync.animate_scene": "armsync.outputs.animate_scene",
    "armsync.animate_sides": "armsync.outputs.animate_sides",
    "armsync.backend": "armsync.fast.backend",
    "armsync.cli_frontier": "armsync.cli.frontier",
    "armsync.cli_parser": "armsync.cli.parser",
    "armsync.cli_scenario": "armsync.cli.scenario",
    "armsync.cli_teleop": "armsync.cli.teleop",
    "armsync.config_control": "armsync.config.control",
    "armsync.config_leader": "armsync.config.leader",
    "armsync.config_link": "armsync.config.link",
    "armsync.config_mapping": "armsync.config.mapping",
    "armsync.config_redundancy": "armsync.config.redundancy",
    "armsync.control.actuators": "armsync.hardware.actuators",
    "armsync.control.mapping": "armsync.models.mapping",
    "armsync.control.sensors": "armsync.hardware.sensors",
    "armsync.controller": "armsync.live.controller",
    "armsync.engines.link": "armsync.hardware.link",
    "armsync.engines.loop": "armsync.loop.compose",
    "armsync.engines.realistic_loop": "armsync.loop.realistic",
    "armsync.engines.state": "armsync.loop.state",
    "armsync.finished": "armsync.studies.finished",
    "armsync.integrate": "armsync.models.integrate",
    "armsync.jobs": "armsync.studies.jobs",
    "armsync.opspace": "armsync.models.opspace",
    "armsync.outdir": "armsync.cli.outdir",
    "armsync.palette": "armsync.outputs.palette",
    "armsync.parallel": "armsync.studies.parallel",
    "armsync.path": "armsync.models.path",
    "armsync.plants": "armsync.engines.plants",
    "armsync.plots": "armsync.outputs.plots",
    "armsync.progress": "armsync.engines.progress",
    "armsync.result": "armsync.results.result",
    "armsync.result_export": "armsync.results.export",
    "armsync.result_load": "armsync.results.load",
    "armsync.scenario": "armsync.config.files",
    "armsync.simulator": "armsync.engines.simulator",
    "armsync.sweep": "armsync.studies.sweep",
    "armsync.sweep_dask": "armsync.studies.sweep_dask",
    "armsync.sweep_pool": "armsync.studies.sweep_pool",
    "armsync.sweep_spec": "armsync.studies.sweep_spec",
    "armsync.sweep_table": "armsync.studies.sweep_table",
    "armsync.teleop": "armsync.config.teleop",
    "armsync.timeseries_parquet": "armsync.results.parquet",
    "armsync.units": "armsync.results.units",
    "armsync.versions": "armsync.results.versions",
    "armsync.video": "armsync.outputs.video",
    "armsync.view": "armsync.outputs.view",
    "armsync.view_meshes": "armsync.outputs.view_meshes",
}


class AliasLoader(importlib.abc.Loader):
    """Loads an old path as the module at its new one."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> None:
        """The default module (replaced in :meth:`exec_module`)."""
        return None

    def exec_module(self, module: ModuleType) -> None:
        """Put the module at the new path in ``sys.modules`` under the old name.

        The import system returns what ``sys.modules`` holds after this call (its
        "replacement" case), so the new module's own attributes stay untouched.
        """
        warnings.warn(f"{module.__name__} moved to {self.target}; the old path goes in a "
                      f"later release", DeprecationWarning, stacklevel=2)
        sys.modules[module.__name__] = importlib.import_module(self.target)


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds the old paths of :data:`MOVED` (and nothing else)."""

    def find_spec(self, fullname: str, path: object = None, target: object = None
                  ) -> importlib.machinery.ModuleSpec | None:
        """A spec that loads the module's new path, for an old path of :data:`MOVED`."""
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, AliasLoader(new))


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedFinder())
