"""``meta/info.json`` of a LeRobot dataset: read and checked before any data file is opened.

The keys :mod:`armsync.recording.lerobot` uses: ``codebase_version`` (one of
:data:`VERSIONS`), ``fps``, ``chunks_size`` (v2.x: episodes per chunk folder), ``data_path``
(the pattern of the data files' names, with the placeholders of its layout) and
``features`` (per feature a table with ``shape`` and ``names``). Each fault is an
``InputError`` naming the file and the key.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from armsync.errors import InputError

#: Dataset layouts this reader understands (``codebase_version`` of ``meta/info.json``).
VERSIONS = ("v2.0", "v2.1", "v3.0")
V2_DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
V3_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"


def read_info(meta: Path) -> dict[str, Any]:
    """``meta/info.json`` (the path ``meta``), checked: the keys the reader uses.

    Raises
    ------
    InputError
        Naming ``meta`` and the key: missing, not JSON, no ``features`` table, an unknown
        ``codebase_version``, a bad ``fps``, ``chunks_size`` or ``data_path``.
    """
    try:
        info = json.loads(meta.read_text("utf-8"))
    except FileNotFoundError:
        raise InputError(f"{meta}: missing: not a LeRobot dataset folder") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{meta}: not valid JSON ({exc})") from None
    if not isinstance(info, dict) or not isinstance(info.get("features"), dict):
        raise InputError(f"{meta}: no 'features' table")
    if info.get("codebase_version") not in VERSIONS:
        raise InputError(f"{meta}: codebase_version {info.get('codebase_version')!r} is not "
                         f"one this reader knows ({', '.join(VERSIONS)})")
    fps = info.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not fps > 0:
        raise InputError(f"{meta}: fps: expected a positive number, got {fps!r}")
    chunks = info.get("chunks_size", 1000)
    if isinstance(chunks, bool) or not isinstance(chunks, int) or chunks < 1:
        raise InputError(f"{meta}: chunks_size: expected an integer >= 1 (episodes per "
                         f"chunk), got {chunks!r}")
    data_path(info, meta)
    return info


def data_path(info: dict[str, Any], meta: Path) -> str:
    """``data_path`` of ``info.json`` (``meta``): a pattern with its layout's placeholders."""
    v2 = info["codebase_version"] != "v3.0"
    default = V2_DATA_PATH if v2 else V3_DATA_PATH
    keys = ("episode_chunk", "episode_index") if v2 else ("chunk_index", "file_index")
    pattern = info.get("data_path", default)
    why = None
    if not isinstance(pattern, str):
        why = "expected a text"
    else:
        try:
            pattern.format(**dict.fromkeys(keys, 0))
        except KeyError as exc:
            why = f"unknown placeholder {{{exc.args[0]}}}"
        except IndexError:
            why = "a placeholder {} without a name"
        except ValueError as exc:
            why = str(exc)
    if why is not None:
        raise InputError(f"{meta}: data_path {pattern!r}: {why}; a {info['codebase_version']} "
                         f"dataset names its files with {{{keys[0]}}} and {{{keys[1]}}}, "
                         f"as in {default!r}")
    return str(pattern)


def feature_names(info: dict[str, Any], feature: str, meta: Path) -> list[str]:
    """The element names of a vector feature (a list, or a one-entry table of a list).

    ``info`` is ``info.json`` (the file ``meta``, for messages).

    Raises
    ------
    InputError
        No such feature (listing the vector features), or one that is not a table, whose
        ``shape`` is not a list of integers, or whose ``names`` do not match it.
    """
    features = info["features"]
    if feature not in features:
        vectors = sorted(k for k, v in features.items() if isinstance(v, dict)
                         and isinstance(v.get("shape"), list) and len(v["shape"]) == 1
                         and v.get("dtype") not in ("video", "image", "string"))
        raise InputError(f"{meta}: no feature {feature!r} "
                         f"(leader.recording.feature); it has {vectors}")
    table = features[feature]
    if not isinstance(table, dict):
        raise InputError(f"{meta}: features.{feature}: expected a table (dtype, shape, "
                         f"names), got {table!r}")
    shape = table.get("shape", [0])
    if not isinstance(shape, list) or not all(
            isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in shape):
        raise InputError(f"{meta}: features.{feature}.shape: expected a list of integers "
                         f"(such as [6]), got {shape!r}")
    names = table.get("names")
    if isinstance(names, dict) and len(names) == 1:  # older datasets: {"motors": [...]}
        names = next(iter(names.values()))
    size = math.prod(shape)
    if names is None:
        return [f"{feature}[{i}]" for i in range(size)]
    if not isinstance(names, list) or len(names) != size:
        raise InputError(f"{meta}: features.{feature}.names does not list its "
                         f"{size} elements: {names!r}")
    return [str(n) for n in names]
