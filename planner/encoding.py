"""Binary encodings of a plan: NumPy ``.npz`` and Apache Arrow IPC streams.

A plan is a table of per-sample columns (``t``, ``pose``, ``phi1``, ``f1``, ...)
plus a few scalars and objects (``status``, ``diagnosis``, ``solver``). JSON
writes every number as text (about 600 B per sample on the paper's plan) and
costs a client tens of milliseconds to parse; the binary forms carry the same
columns with the same dtypes as raw little-endian buffers:

- ``application/x-npz`` (``.npz``): one array per column, as ``Plan.array``
  returns it (float64 N, N x 2 or N x 3; bool; unicode sample statuses), plus
  ``__meta__``, a UTF-8 JSON document with the non-column fields. Read it with
  ``numpy.load`` alone.
- ``application/vnd.apache.arrow.stream`` (``.arrow``): one record batch, one
  field per column (vectors as ``fixed_size_list<double>[2|3]``, statuses as
  ``string``), the non-column fields as JSON under the schema metadata key
  ``rolling_contacts.meta``. Read it with ``pyarrow.ipc.open_stream`` or any
  Arrow implementation (polars, DuckDB, arrow-js).

Both decode back to a :class:`~planner.models.Plan` equal to the original
(:func:`decode_plan`); a test holds every column identical, bit for bit.

:func:`write_plan` writes the same bytes as :func:`encode_plan` piece by piece
into a file-like sink (the service's solver process streams a large reply that
way, :mod:`service.worker`): JSON one field at a time, npz one zip member at a
time, Arrow one IPC buffer at a time. After each piece whose bytes are final it
calls the sink's ``commit()`` if it has one.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from enum import Enum
from typing import Any

import numpy as np
from pydantic import BaseModel

from planner.models import Plan

NPZ_MEDIA_TYPE = "application/x-npz"
ARROW_MEDIA_TYPE = "application/vnd.apache.arrow.stream"
JSON_MEDIA_TYPE = "application/json"
MEDIA_TYPES = {"npz": NPZ_MEDIA_TYPE, "arrow": ARROW_MEDIA_TYPE, "json": JSON_MEDIA_TYPE}
_META_KEY = "__meta__"
_ARROW_META_KEY = b"rolling_contacts.meta"


def _split(plan: Plan) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Split a plan into its per-sample columns (numpy arrays) and its other fields (JSON-ready)."""
    columns: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {}
    for name in type(plan).model_fields:
        value = getattr(plan, name)
        if isinstance(value, np.ndarray):
            columns[name] = value
        elif isinstance(value, BaseModel):
            meta[name] = value.model_dump(mode="json")
        elif isinstance(value, Enum):
            meta[name] = value.value
        else:
            meta[name] = value
    return columns, meta


def _assemble(columns: dict[str, Any], meta: dict[str, Any]) -> Plan:
    """Validate decoded columns and metadata into a Plan and metadata (the JSON path's validation)."""
    return Plan.model_validate({**meta, **columns})


# --------------------------------------------------------------------------- npz


def encode_npz(plan: Plan, *, compress: bool = False) -> bytes:
    """Encode the plan as an ``.npz`` archive (see the module docstring for its layout).

    Parameters
    ----------
    plan : Plan
        The plan to encode.
    compress : bool
        Deflate each member (smaller, slower to write and read). HTTP clients
        usually ask for gzip on the whole body instead (``Accept-Encoding``).
    """
    members = _npz_members(plan)
    buf = io.BytesIO()
    if compress:
        np.savez_compressed(buf, **members)  # type: ignore[arg-type]
    else:
        np.savez(buf, **members)  # type: ignore[arg-type]
    return buf.getvalue()


def _npz_members(plan: Plan) -> dict[str, np.ndarray]:
    columns, meta = _split(plan)
    members = dict(columns)
    members[_META_KEY] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return members


def _committer(sink: Any) -> Callable[[], None]:
    return getattr(sink, "commit", None) or (lambda: None)


def write_npz(plan: Plan, sink: Any) -> None:
    """Write :func:`encode_npz`'s bytes (uncompressed) into a seekable ``sink``, member by member.

    The loop of ``numpy.savez`` (a stored zip64 member per array, written with
    ``numpy.lib.format.write_array``, the central directory at the end), with
    ``sink.commit()`` after each member: ``zipfile`` seeks back only to the header
    of the member it is writing, so the bytes before it are final.
    """
    import zipfile

    commit = _committer(sink)
    with zipfile.ZipFile(sink, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zipf:
        for key, value in _npz_members(plan).items():
            with zipf.open(key + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
            commit()
    commit()


def decode_npz_columns(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Columns and metadata of an ``.npz`` plan, without building a Plan (the fast path)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        columns = {k: archive[k] for k in archive.files if k != _META_KEY}
        meta = json.loads(archive[_META_KEY].tobytes().decode()) if _META_KEY in archive else {}
    return columns, meta


# --------------------------------------------------------------------------- Arrow


def encode_arrow(plan: Plan) -> bytes:
    """Encode the plan as one Arrow IPC stream (see the module docstring for its layout)."""
    import pyarrow as pa

    sink = pa.BufferOutputStream()
    _write_arrow_stream(plan, sink)
    return sink.getvalue().to_pybytes()


class _AppendOnly:
    """A sink seen as an append-only stream: every write is final, so each is committed."""

    def __init__(self, sink: Any):
        self._sink, self._commit = sink, _committer(sink)
        self.closed = False

    def write(self, data: Any) -> int:
        n = self._sink.write(data)
        self._commit()
        return n

    def flush(self) -> None:
        self._sink.flush()


def write_arrow(plan: Plan, sink: Any) -> None:
    """Write :func:`encode_arrow`'s bytes into ``sink``, committing after each IPC buffer."""
    _write_arrow_stream(plan, _AppendOnly(sink))


def _write_arrow_stream(plan: Plan, sink: Any) -> None:
    import pyarrow as pa

    columns, meta = _split(plan)
    arrays, fields = [], []
    for name, col in columns.items():
        if col.ndim == 2:
            flat = pa.array(np.ascontiguousarray(col, dtype=np.float64).ravel())
            arr = pa.FixedSizeListArray.from_arrays(flat, col.shape[1])
        elif col.dtype.kind == "U":
            arr = pa.array(col.tolist(), type=pa.string())
        else:
            arr = pa.array(col)
        arrays.append(arr)
        fields.append(pa.field(name, arr.type, nullable=False))
    schema = pa.schema(fields, metadata={_ARROW_META_KEY: json.dumps(meta).encode()})
    batch = pa.record_batch(arrays, schema=schema)
    with pa.ipc.new_stream(sink, schema) as writer:
        writer.write_batch(batch)


def decode_arrow_columns(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Columns (numpy, same dtypes and shapes as ``Plan.array``) and metadata of an Arrow plan."""
    import pyarrow as pa

    reader = pa.ipc.open_stream(pa.py_buffer(data))
    table = reader.read_all()
    raw = (table.schema.metadata or {}).get(_ARROW_META_KEY)
    meta = json.loads(raw.decode()) if raw else {}
    columns: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(col.type):
            width = col.type.list_size
            columns[name] = col.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
        elif pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            columns[name] = np.asarray(col.to_pylist(), dtype=str)
        else:
            columns[name] = col.to_numpy(zero_copy_only=False)
    return columns, meta


# --------------------------------------------------------------------------- JSON


def write_json(plan: Plan, sink: Any) -> None:
    """Write :func:`~planner.models.dump_plan_json`'s bytes into ``sink``, one field at a time.

    The same document: ``{``, then per field its orjson-quoted name, ``:`` and its
    orjson value (the same options), separated by ``,``, then ``}``; a test holds
    the bytes equal to the one-call encoding.
    """
    import orjson

    from planner.models import plan_json_fields

    commit = _committer(sink)
    sep = b"{"
    for name, value in plan_json_fields(plan).items():
        sink.write(sep + orjson.dumps(name) + b":")
        sink.write(orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY))
        commit()
        sep = b","
    sink.write(b"}" if sep == b"," else b"{}")
    commit()


# --------------------------------------------------------------------------- dispatch


def write_plan(plan: Plan, fmt: str, sink: Any) -> None:
    """Write ``plan`` as ``json``, ``npz`` or ``arrow`` into ``sink``: :func:`encode_plan`'s bytes."""
    writers = {"json": write_json, "npz": write_npz, "arrow": write_arrow}
    if fmt not in writers:
        raise ValueError(f"format: {fmt!r} is not one of json, npz, arrow")
    writers[fmt](plan, sink)



def encode_plan(plan: Plan, fmt: str) -> bytes:
    """Encode ``plan`` as ``json``, ``npz`` or ``arrow``."""
    if fmt == "npz":
        return encode_npz(plan)
    if fmt == "arrow":
        return encode_arrow(plan)
    if fmt == "json":
        from planner.models import dump_plan_json

        return dump_plan_json(plan)
    raise ValueError(f"format: {fmt!r} is not one of json, npz, arrow")


def decode_plan(data: bytes, fmt: str) -> Plan:
    """Decode a Plan from bytes written by :func:`encode_plan` (validated as the JSON path is)."""
    if fmt == "npz":
        return _assemble(*decode_npz_columns(data))
    if fmt == "arrow":
        return _assemble(*decode_arrow_columns(data))
    if fmt == "json":
        return Plan.model_validate_json(data)
    raise ValueError(f"format: {fmt!r} is not one of json, npz, arrow")


def format_from_path(path: str) -> str:
    """``json``, ``npz`` or ``arrow`` from a file name's suffix (``.json`` when unknown)."""
    lower = str(path).lower()
    if lower.endswith(".npz"):
        return "npz"
    if lower.endswith((".arrow", ".arrows", ".ipc")):
        return "arrow"
    return "json"
