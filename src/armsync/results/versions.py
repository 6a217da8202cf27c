"""Versions of the software a result was made with (read from package metadata)."""

from __future__ import annotations

import functools
import platform

from armsync._version import __version__

#: Distributions whose versions a result records (those installed; read from metadata).
RECORDED_PACKAGES = ("numpy", "scipy", "matplotlib", "numba", "pin", "example-robot-data",
                     "mujoco", "dask", "pyarrow")


@functools.cache
def _installed_versions(extra: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version


    out = [("armsync", __version__), ("python", platform.python_version())]
    for name in (*RECORDED_PACKAGES, *extra):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            continue
    return tuple(out)


def installed_versions(extra: tuple[str, ...] = ()) -> dict[str, str]:
    """Versions of armsync, Python, :data:`RECORDED_PACKAGES` and ``extra`` where installed.

    Read from the package metadata once a process (about 8 ms).
    """
    return dict(_installed_versions(extra))
