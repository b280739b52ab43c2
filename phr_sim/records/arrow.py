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


def _field(entity: str, descriptor, kind: pa.DataType) -> pa.Field:
    """The field of ``entity``'s column of the component of ``descriptor``, of Arrow type ``kind``."""
    metadata = {"rerun:kind": "data", "rerun:entity_path": entity, "rerun:archetype": descriptor.archetype,
                "rerun:component": descriptor.component, "rerun:component_type": descriptor.component_type}
    return pa.field(f"{entity}:{descriptor.component}", kind, metadata=metadata)


def _lists(instances: pa.Array, offsets: np.ndarray) -> pa.ListArray:
    """Row ``i`` of the list array: the instances ``offsets[i]`` to ``offsets[i + 1]``."""
    return pa.ListArray.from_arrays(pa.array(np.asarray(offsets, dtype=np.int32)), instances)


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


def columns(rows: Iterable[tuple[str, object, object]]) -> list[Column]:
    """The column of each of ``rows`` ``(entity, descriptor, values)``: ``values`` (n, width, ...)
    as n rows of ``width`` instances each of the component of ``descriptor`` on ``entity`` (a
    static row: n = 1). The columns of one component are built at once, one Arrow array of all
    their rows and a slice of it per entity, not an array, offsets and list per column
    (docs/records.md measures it)."""
    groups: dict[tuple, tuple[object, list[str], list[np.ndarray]]] = {}
    for entity, descriptor, values in rows:
        key = (descriptor.archetype, descriptor.component, descriptor.component_type)
        _, entities, arrays = groups.setdefault(key, (descriptor, [], []))
        entities.append(entity)
        arrays.append(np.asarray(values))
    out = []
    for descriptor, entities, arrays in groups.values():
        counts = [len(a) for a in arrays]
        widths = np.repeat([a.shape[1] for a in arrays], counts)
        flat = np.concatenate([a.reshape(a.shape[0] * a.shape[1], *a.shape[2:]) for a in arrays])
        lists = _lists(instances(descriptor, flat), np.concatenate([[0], np.cumsum(widths)]))
        starts = np.cumsum([0] + counts).tolist()
        out += [Column(_field(entity, descriptor, lists.type), lists.slice(start, count))
                for entity, start, count in zip(entities, starts, counts)]
    return out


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
