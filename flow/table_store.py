"""Table files (``.npz``, no pickles) with metadata and a content hash, and the table cache.

A file holds the arrays ``cart``, ``band``, ``mean_velocity`` and ``metadata`` (JSON text); the
metadata's ``content_sha256`` is the SHA-256 of the arrays' bytes and of the rest of the
metadata. Loading recomputes it and rejects a file that is corrupt, truncated, of another
format, or (through the cache) built for another geometry. The cache directory is
``tables/`` under the cache root (:mod:`flow.cache`), one file per geometry, grid and version
of the code that computes tables (:func:`sources_hash`).
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import uuid
import zipfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .lattice import Lattice
from .shapes import FILE_KINDS, Polygon, make_shape
from .table import FORMAT

log = logging.getLogger(__name__)

_ARRAYS = ("cart", "band", "mean_velocity")


class TableFileError(ValueError):
    """A table file that is corrupt or does not match what was asked for."""


def content_hash(arrays: dict[str, np.ndarray], metadata: dict) -> str:
    h = hashlib.sha256()
    for name in _ARRAYS:
        a = np.ascontiguousarray(arrays[name], dtype=np.float64)
        h.update(name.encode() + str(a.shape).encode() + a.tobytes())
    meta = {k: v for k, v in metadata.items() if k != "content_sha256"}
    h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()


def save(table, path: str | Path) -> Path:
    """Write ``table`` to ``path`` (``.npz``) with its content hash; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"cart": table.cart, "band": table.band, "mean_velocity": table.mean_velocity}
    meta = dict(table.metadata)
    meta["content_sha256"] = content_hash(arrays, meta)
    table.metadata = meta
    # a name of its own: two processes building the same new table must not share one
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.part")
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, metadata=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    os.replace(tmp, path)
    return path


def load(path: str | Path, expect: Lattice | None = None):
    """Read and verify a table file; ``expect`` checks that it is for that geometry."""
    from .table import FlowTable

    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.array(z[k]) for k in _ARRAYS}
            meta = json.loads(str(z["metadata"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as exc:
        raise TableFileError(f"{path}: not a readable flow table ({type(exc).__name__}: {exc})") from exc
    if meta.get("format") != FORMAT:
        raise TableFileError(f"{path}: table format {meta.get('format')!r}, expected {FORMAT}")
    if meta.get("content_sha256") != content_hash(arrays, meta):
        raise TableFileError(f"{path}: content hash mismatch (file corrupt or edited)")
    shape_params = dict(meta["shape"])
    kind = shape_params.pop("shape")
    if kind in FILE_KINDS:  # the outline as stored: the table does not need the user's file
        shape = Polygon(tuple(map(tuple, meta["outline"])))
    else:
        shape = make_shape(kind, **shape_params)
    sy = meta.get("spacing_y")
    lattice = Lattice(float(meta["spacing"]), shape, None if sy is None else float(sy))
    if expect is not None and (lattice.periods != expect.periods
                               or kind != expect.shape.kind
                               or meta.get("shape_digest") != expect.shape.digest()):
        what = (" (the outline file changed)" if kind == expect.shape.kind and kind in FILE_KINDS
                else "")
        raise TableFileError(f"{path}: built for {lattice.params()}, asked for "
                             f"{expect.params()}{what}")
    n = int(meta["resolution"])
    m = int(meta.get("resolution_y", n))
    quadrant = meta.get("domain", "quadrant") == "quadrant"
    if arrays["cart"].shape[1:] != ((n + 1, m + 1, 2) if quadrant else (2 * n, 2 * m, 2)):
        raise TableFileError(f"{path}: grid shape {arrays['cart'].shape} does not match resolution {n}")
    return FlowTable(lattice, n, arrays["cart"], arrays["band"], arrays["mean_velocity"], meta)


def cache_dir() -> Path:
    from .cache import cache_root

    return cache_root() / "tables"


#: The modules a table's values come from (tests/test_table_store.py checks that this holds
#: every flow module that flow.table imports, directly or through others).
TABLE_SOURCES = ("table", "table_kernels", "field", "lattice", "shapes", "obstacle_kernels",
                 "bem", "bem_kernels", "bem_quadrature", "bem_solution", "solution", "fem",
                 "fem_probe", "mesh", "gmsh_lock")


def sources_hash() -> str:
    """SHA-256 (16 hex digits) of :data:`TABLE_SOURCES`: tables built by other code are not
    reused (the cache is shared by every installed version of a user)."""
    from .version import digest_files

    here = Path(__file__).resolve().parent
    return digest_files((name, here / f"{name}.py") for name in TABLE_SOURCES)


def cache_key(lattice: Lattice, n: int, bem_settings=None, method: str | None = None,
              fem_sizes=None) -> str:
    from .bem import BEMSettings
    from .table import fem_table_sizes, table_method

    method = table_method(lattice) if method is None else method
    solver = (asdict(bem_settings or BEMSettings()) if method == "bem"
              else asdict(fem_sizes or fem_table_sizes()))
    spec = {"format": FORMAT, "spacing": lattice.spacing, "shape": lattice.shape.digest(),
            "n": n, method: solver, "sources": sources_hash(),
            **({} if lattice.square else {"spacing_y": lattice.spacing_y})}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def cached_table(lattice: Lattice, n: int | None = None, interpolation: str | None = None,
                 bem_settings=None, rebuild: bool = False, method: str | None = None,
                 fem_sizes=None):
    """The table for this geometry and grid: from the cache, or built and stored there.

    ``interpolation`` is recorded as the default of a newly built table only; lookups choose
    theirs in :class:`flow.table.LatticeFlow`. ``method`` (default
    :func:`flow.table.table_method`: BEM for a smooth pillar, FEM otherwise) and its settings
    are part of the cache key.
    """
    from .table import DEFAULT_GRID, DEFAULT_INTERPOLATION, build

    n = DEFAULT_GRID if n is None else n
    key = cache_key(lattice, n, bem_settings, method, fem_sizes)
    path = cache_dir() / f"flow-table-{key}.npz"
    if path.exists() and not rebuild:
        table = load(path, expect=lattice)
        log.info("flow table from cache %s", path)
    else:
        table = build(lattice, n, interpolation or DEFAULT_INTERPOLATION, bem_settings, method,
                      fem_sizes)
        save(table, path)
        log.info("flow table built and cached at %s", path)
    return table
