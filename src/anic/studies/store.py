"""The run store of the studies: resumable directories, atomic writes, digests, tables, intervals.

- :func:`check_dir`: a study directory (``--out``) is new or empty (start), or holds ``manifest.json``
  with the same definition (resume); anything else is a :class:`anic.StudyDirError` naming the first
  item that differs.
- :func:`atomic_write`: a file is either absent/old or complete (temporary file, fsync, ``os.replace``).
- :func:`config_digest`: the SHA-256 of a scenario without the study's own keys.
- :func:`write_parquet`: a table with the study's definition and units in its metadata.
- :func:`wilson`: the 95 % Wilson interval of a success count.
- :func:`dump_data` / :func:`load_data`: a state file of numbers and JSON (one ``.npz``), never
  pickle: nothing read back from a directory is executable.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import StudyDirError
from ..scenario.resolve import to_toml

__all__ = [
    "atomic_write",
    "check_dir",
    "config_digest",
    "dump_data",
    "jax_version",
    "json_default",
    "load_data",
    "no_nan",
    "write_parquet",
    "wilson",
]


def atomic_write(path: Path, data: bytes | str) -> None:
    """Write ``path`` so that it is either absent/old or complete: temporary file, fsync, os.replace."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:  # pragma: no cover - a file system without directory fsync
        pass


def config_digest(cfg: Mapping[str, Any], skip_prefix: str) -> str:
    """SHA-256 of the scenario without the keys of the study itself (``montecarlo.``, ``tune.``)."""
    scenario = {k: v for k, v in cfg.items() if not k.startswith(skip_prefix)}
    return hashlib.sha256(to_toml(scenario, comments=False).encode()).hexdigest()


def check_dir(out: Path, definition: Mapping[str, Any], kind: str, long_name: str, order: list[str] | tuple[str, ...] = ()) -> bool:
    """Check a resumable output directory (a Monte Carlo study, a tuning): True if ``out`` holds
    ``manifest.json`` with the same definition (resume), False if it is absent or empty (start);
    :class:`StudyDirError` naming the first differing item (in ``order``) otherwise."""
    where = str(out)
    if out.exists() and not out.is_dir():
        raise StudyDirError(where, "exists and is not a directory")
    man = out / "manifest.json"
    if man.exists():
        try:
            old = json.loads(man.read_text())["definition"]
        except (OSError, ValueError, KeyError, TypeError):
            raise StudyDirError(where, f"{str(man)!r} is unreadable; delete {where!r} or use another --out") from None
        order = list(order)
        keys = sorted(set(old) | set(definition), key=lambda k: (order.index(k) if k in order else len(order), k))
        diff = [k for k in keys if old.get(k) != definition.get(k)]
        if diff:
            k = diff[0]
            what = "the base scenario differs" if k == "base_config_sha256" else f"{k}: {old.get(k)!r} there, {definition.get(k)!r} now"
            raise StudyDirError(
                where,
                f"holds a different {kind} ({what}"
                f"{'; also ' + ', '.join(diff[1:]) if diff[1:] else ''}); use another --out or delete it to start over",
            )
        return True
    if out.exists() and any(out.iterdir()):
        raise StudyDirError(where, f"is not empty and holds no {long_name} (no manifest.json); use another --out")
    return False


def json_default(x: Any) -> Any:  # pragma: no cover - numpy scalars that slipped through
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(type(x).__name__)


def no_nan(x: Any) -> Any:
    """NaN (an empty metric window) as JSON null, recursively."""
    if isinstance(x, dict):
        return {k: no_nan(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [no_nan(v) for v in x]
    if isinstance(x, (float, np.floating)) and x != x:
        return None
    return x


def jax_version() -> str:
    return jax.__version__


def write_parquet(path: Path, columns: Mapping[str, list], types: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
    """Write ``columns`` (name -> values; float64 unless ``types`` names a pyarrow type) as Parquet,
    ``meta`` as JSON under the schema's ``anic`` metadata key, atomically."""
    arrays = {c: pa.array(v, type=types.get(c, pa.float64())) for c, v in columns.items()}
    table = pa.table(arrays).replace_schema_metadata({"anic": json.dumps(meta)})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_write(path, buf.getvalue())


def read_parquet(path: Path) -> list[dict]:
    """The rows of a Parquet file as dicts (column -> value)."""
    return pq.read_table(path).to_pylist()


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials (95 % by default); (NaN, NaN) for n = 0."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


# --------------------------------------------------------------------------- data-only state files

_STATE_JSON = "state.json"


def dump_data(tree: Any) -> bytes:
    """``tree`` (dicts with string keys, lists, tuples, str, bool, int, float, None, numpy arrays and
    scalars) as one ``.npz`` file: the structure as JSON (entry ``state.json``), every array as its
    own entry. Numbers come back bit for bit (JSON writes floats exactly; numpy scalars keep their
    dtype); nothing in the file is executable (:func:`load_data` reads it with ``allow_pickle=False``).
    Anything else (an object, an object array) is a ``TypeError``: it has no data-only form."""
    arrays: dict[str, np.ndarray] = {}

    def enc(x: Any) -> Any:
        if isinstance(x, np.ndarray):
            if x.dtype.hasobject:
                raise TypeError("an object array has no data-only form")
            name = f"a{len(arrays)}"
            arrays[name] = x
            return {"__array__": name}
        if isinstance(x, np.generic):
            return {"__scalar__": x.dtype.str, "value": x.item()}
        if isinstance(x, dict):
            if not all(isinstance(k, str) for k in x) or any(k.startswith("__") and k.endswith("__") for k in x):
                raise TypeError(f"dict keys must be plain strings, got {list(x)!r}")
            return {k: enc(v) for k, v in x.items()}
        if isinstance(x, tuple):
            return {"__tuple__": [enc(v) for v in x]}
        if isinstance(x, list):
            return [enc(v) for v in x]
        if x is None or isinstance(x, (bool, int, float, str)):
            return x
        raise TypeError(f"{type(x).__name__} has no data-only form")

    text = json.dumps(enc(tree))
    buf = io.BytesIO()
    entries: dict[str, Any] = {_STATE_JSON: np.frombuffer(text.encode(), np.uint8), **arrays}
    np.savez_compressed(buf, **entries)
    return buf.getvalue()


def load_data(path: Path) -> Any:
    """The tree :func:`dump_data` wrote to ``path`` (no pickle: object arrays are refused)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    text = arrays.pop(_STATE_JSON).tobytes().decode()

    def dec(x: Any) -> Any:
        if isinstance(x, list):
            return [dec(v) for v in x]
        if isinstance(x, dict):
            if "__array__" in x:
                return arrays[x["__array__"]]
            if "__scalar__" in x:
                return np.dtype(x["__scalar__"]).type(x["value"])
            if "__tuple__" in x:
                return tuple(dec(v) for v in x["__tuple__"])
            return {k: dec(v) for k, v in x.items()}
        return x

    return dec(json.loads(text))
