"""Rerun chunks written as Arrow record batches: the columns of many entities in one batch.

``RecordingStream.log`` and ``send_columns`` convert and send one entity at a time (some 100 us
of Python each); a record batch whose columns name their entity and component in Rerun's own
metadata (``rerun:entity_path``, ``rerun:archetype``, ``rerun:component``,
``rerun:component_type``) becomes one chunk per entity in one call
(``rerun.chunk.Chunk.from_record_batch``), the same chunks ``send_columns`` makes. Component
types and descriptors are Rerun's own (``Archetype.descriptor_x()``, the component batch's Arrow type).
"""

from __future__ import annotations

import functools
from typing import Iterable, NamedTuple

import numpy as np
import pyarrow as pa
import rerun as rr


class Column(NamedTuple):
    """One component of one entity: its Arrow field and its rows (a list array, one list of
    instances per row)."""

    field: pa.Field
    rows: pa.Array


def column(entity: str, descriptor, instances: pa.Array, offsets: np.ndarray) -> Column:
    """The column of ``entity`` holding ``instances`` of the component of ``descriptor``
    (``rr.Scalars.descriptor_scalars()``, ...), row ``i`` the instances ``offsets[i]`` to
    ``offsets[i + 1]``."""
    metadata = {"rerun:kind": "data", "rerun:entity_path": entity, "rerun:archetype": descriptor.archetype,
                "rerun:component": descriptor.component, "rerun:component_type": descriptor.component_type}
    rows = pa.ListArray.from_arrays(pa.array(np.asarray(offsets, dtype=np.int32)), instances)
    return Column(pa.field(f"{entity}:{descriptor.component}", rows.type, metadata=metadata), rows)


def instances(descriptor, values: np.ndarray) -> pa.Array:
    """``values`` (m, ...) as m instances of the component of ``descriptor``, in its Arrow type
    (that of its batch type ``rr.components.XBatch``, which enumerations have too): a fixed-size
    list for vectors, quaternions and triangles, else flat; colours are packed ``0xRRGGBBAA``
    already, enumerations given by their number."""
    kind, inner, dtype = _arrow_type(descriptor.component_type)
    flat = pa.array(np.ascontiguousarray(values, dtype=dtype).reshape(-1), type=inner)
    return pa.FixedSizeListArray.from_arrays(flat, type=kind) if inner is not kind else flat


@functools.cache
def _arrow_type(component_type: str) -> tuple[pa.DataType, pa.DataType, np.dtype]:
    """The Arrow type of a component (``rerun.components.Translation3D``), the type of its values
    (the same, or the fixed-size list's items) and their numpy dtype: looked up once per type."""
    kind = getattr(rr.components, component_type.rsplit(".", 1)[1] + "Batch")._ARROW_DATATYPE
    inner = kind.value_type if pa.types.is_fixed_size_list(kind) else kind
    return kind, inner, np.dtype(inner.to_pandas_dtype())


def rows(entity: str, descriptor, values) -> Column:
    """``values`` (n, width, ...) as n rows of ``width`` instances each."""
    values = np.asarray(values)
    n, width = values.shape[:2]
    return column(entity, descriptor, instances(descriptor, values.reshape(n * width, *values.shape[2:])),
                  np.arange(0, n * width + 1, width, dtype=np.int32))


def send(rec: rr.RecordingStream, columns: Iterable[Column], times_ns: np.ndarray | None = None,
         timeline: str = "") -> None:
    """The chunks of ``columns`` to ``rec``: on ``timeline`` at ``times_ns`` (one per row), or
    static (``times_ns`` None: one row each)."""
    columns = list(columns)
    if not columns:
        return
    fields, arrays = [c.field for c in columns], [c.rows for c in columns]
    if times_ns is not None:
        fields.insert(0, pa.field(timeline, pa.duration("ns"), metadata={"rerun:kind": "index", "rerun:index_name": timeline}))
        arrays.insert(0, pa.array(np.asarray(times_ns, dtype=np.int64), type=pa.duration("ns")))
    batch = pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))
    rec.send_chunks(rr.chunk.Chunk.from_record_batch(batch, index=None if times_ns is None else timeline))
