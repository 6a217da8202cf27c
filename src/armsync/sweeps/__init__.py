"""Built-in example sweep files (TOML), run with ``armsync sweep NAME --out DIR``."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def builtin_sweeps() -> list[str]:
    """Names of the built-in example sweeps."""
    return sorted(f.name.removesuffix(".toml") for f in resources.files("armsync.sweeps")
                  .iterdir() if f.name.endswith(".toml"))


def builtin_sweep_path(name: str) -> Path:
    """Path of a built-in sweep file."""
    return Path(str(resources.files("armsync.sweeps").joinpath(f"{name}.toml")))
