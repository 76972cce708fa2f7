"""The Arrow encoding of :class:`~common.dashboard_logger.StationLogger`'s batches (its fast
path).

``send_columns`` costs ~100-200 µs per entity per call here, whatever the number of rows, most
of it in Python (archetype conversion). One Arrow record batch holding the columns of several
entities, tagged with Rerun's column metadata and sent with ``rr.send_record_batch`` (split per
entity in Rust), costs about as much as one ``send_columns``. The types are checked once
against what rerun's own archetypes produce; on any mismatch the logger falls back to
``send_columns``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import pyarrow as pa
import rerun as rr

from common.dashboard import SIM_TIME, WALL_TIME

_FSL3 = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)  # one Vec3D / Position3D
_FSL9 = pa.list_(pa.field("item", pa.float32(), nullable=False), 9)  # one Mat3x3, column-major
_VEC3_CELL = pa.list_(_FSL3)  # a row of Position3D / Vector3D
_STRIP = pa.list_(pa.field("item", _FSL3, nullable=False))  # one LineStrip3D
_STRIPS_CELL = pa.list_(_STRIP)  # a row of LineStrip3D
_MAT3_CELL = pa.list_(_FSL9)  # a row of TransformMat3x3
_KIND_DATA = {rr.RERUN_KIND: b"data"}
_INDEX_FIELDS = (
    pa.field(
        SIM_TIME,
        pa.duration("ns"),
        nullable=False,
        metadata={rr.RERUN_KIND: rr.RERUN_KIND_INDEX, rr.SORBET_INDEX_NAME: SIM_TIME},
    ),
    pa.field(
        WALL_TIME,
        pa.timestamp("ns"),
        nullable=False,
        metadata={rr.RERUN_KIND: rr.RERUN_KIND_INDEX, rr.SORBET_INDEX_NAME: WALL_TIME},
    ),
)
# component -> (archetype, component type, Arrow type of a row)
_EXPECTED = {
    "Scalars:scalars": ("Scalars", "Scalar", pa.list_(pa.float64())),
    "LineStrips3D:strips": ("LineStrips3D", "LineStrip3D", _STRIPS_CELL),
    "Points3D:positions": ("Points3D", "Position3D", _VEC3_CELL),
    "Arrows3D:origins": ("Arrows3D", "Position3D", _VEC3_CELL),
    "Arrows3D:vectors": ("Arrows3D", "Vector3D", _VEC3_CELL),
    "Transform3D:translation": ("Transform3D", "Translation3D", _VEC3_CELL),
    "Transform3D:mat3x3": ("Transform3D", "TransformMat3x3", _MAT3_CELL),
}


@functools.cache
def fast_path_available() -> bool:
    """Whether this rerun encodes the logged archetypes as this module does (checked once)."""
    try:
        z = np.zeros((1, 2, 3))
        probes = (
            rr.Scalars.columns(scalars=np.zeros(1)),
            rr.LineStrips3D.columns(strips=z),
            rr.Points3D.columns(positions=z[0]),
            rr.Arrows3D.columns(origins=z[0], vectors=z[0]),
            rr.Transform3D.columns(translation=z[0], mat3x3=np.zeros((2, 3, 3))),
        )
        got = {}
        for cols in probes:
            for c in cols:
                d = c.component_descriptor()
                got[d.component] = (d.archetype, d.component_type, c.as_arrow_array().type)
        for comp, (arch, ctype, typ) in _EXPECTED.items():
            if got.get(comp) != (f"rerun.archetypes.{arch}", f"rerun.components.{ctype}", typ):
                return False
        return callable(getattr(rr, "send_record_batch", None))
    except Exception:
        return False


def _field(entity: str, component: str, typ: pa.DataType) -> pa.Field:
    arch, ctype, _ = _EXPECTED[component]
    return pa.field(
        f"{entity}:{component}",
        typ,
        metadata={
            **_KIND_DATA,
            rr.SORBET_ENTITY_PATH: entity,
            rr.SORBET_ARCHETYPE_NAME: f"rerun.archetypes.{arch}",
            rr.SORBET_COMPONENT: component,
            rr.SORBET_COMPONENT_TYPE: f"rerun.components.{ctype}",
        },
    )


def _buf(typ: pa.DataType, values: np.ndarray) -> pa.Array:
    """A primitive Arrow array over a contiguous numpy array, zero-copy (``pa.array(x,
    type=...)`` costs 5-10x more per call, which matters at ~10 arrays per send)."""
    values = np.ascontiguousarray(values)
    return pa.Array.from_buffers(typ, len(values), [None, pa.py_buffer(values)])


_F32, _F64, _I32 = pa.float32(), pa.float64(), pa.int32()
_DURATION_NS, _TIMESTAMP_NS = pa.duration("ns"), pa.timestamp("ns")


def _time_arrays(t_sim: np.ndarray, t_wall: np.ndarray) -> list[pa.Array]:
    return [
        _buf(_DURATION_NS, np.round(t_sim * 1e9).astype(np.int64)),
        _buf(_TIMESTAMP_NS, np.round(t_wall * 1e9).astype(np.int64)),
    ]


def _vec3(values: np.ndarray) -> pa.Array:
    flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
    return pa.Array.from_buffers(_FSL3, len(flat) // 3, [None], children=[_buf(_F32, flat)])


def _offsets(lengths: np.ndarray) -> pa.Array:
    out = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=out[1:])
    return _buf(_I32, out)


def _uniform_offsets(rows: int, step: int) -> pa.Array:
    return _buf(_I32, np.arange(0, (rows + 1) * step, step, dtype=np.int32))


def send_scalars(
    stream, schemas: dict, entities: Sequence[str], t_sim, t_wall, idx: tuple, vals: np.ndarray
) -> None:
    """Send the rows ``vals`` of the scalar entities ``entities[j]`` (j in ``idx``) as one
    record batch; ``schemas`` caches each group's schema."""
    key = ("scalars", idx)
    schema = schemas.get(key)
    if schema is None:
        fields = [_field(entities[j], "Scalars:scalars", _F64) for j in idx]
        schema = schemas[key] = pa.schema([*_INDEX_FIELDS, *fields])
    arrays = [*_time_arrays(t_sim, t_wall), *(_buf(_F64, v) for v in vals)]
    rr.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema), recording=stream)


def send_spatial(stream, schemas: dict, root: str, t_sim, t_wall, pos: np.ndarray, arrow) -> None:
    """Send arm poses ``pos`` (rows, n_links, 3) under ``<root>/arm`` and, if ``arrow`` is
    given (origins, vectors, arrows per row), the force arrows under ``<root>/contact_force``,
    as one record batch; ``schemas`` caches the schema."""
    rows, n_links = pos.shape[:2]
    key = ("spatial", arrow is not None)
    schema = schemas.get(key)
    if schema is None:
        arm = f"{root}/arm"
        fields = [
            _field(arm, "LineStrips3D:strips", _STRIPS_CELL),
            _field(arm, "Points3D:positions", _VEC3_CELL),
        ]
        if arrow is not None:
            force = f"{root}/contact_force"
            fields += [
                _field(force, "Arrows3D:origins", _VEC3_CELL),
                _field(force, "Arrows3D:vectors", _VEC3_CELL),
            ]
        schema = schemas[key] = pa.schema([*_INDEX_FIELDS, *fields])
    points = _vec3(pos)
    per_row = _uniform_offsets(rows, n_links)
    strip = pa.ListArray.from_arrays(per_row, points, type=_STRIP)
    arrays = [
        *_time_arrays(t_sim, t_wall),
        pa.ListArray.from_arrays(_uniform_offsets(rows, 1), strip, type=_STRIPS_CELL),
        pa.ListArray.from_arrays(per_row, points, type=_VEC3_CELL),
    ]
    if arrow is not None:
        origins, vectors, lengths = arrow
        offs = _offsets(lengths)
        arrays += [
            pa.ListArray.from_arrays(offs, _vec3(origins), type=_VEC3_CELL),
            pa.ListArray.from_arrays(offs, _vec3(vectors), type=_VEC3_CELL),
        ]
    rr.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema), recording=stream)


def send_strips(stream, schemas: dict, entity: str, t_sim, t_wall, strips: np.ndarray) -> None:
    """Send one line strip per row, ``strips`` (rows, points, 3), under ``entity`` as one
    record batch (LineStrips3D); ``schemas`` caches the schema."""
    rows, n_points = strips.shape[:2]
    key = ("strips", entity)
    schema = schemas.get(key)
    if schema is None:
        field = _field(entity, "LineStrips3D:strips", _STRIPS_CELL)
        schema = schemas[key] = pa.schema([*_INDEX_FIELDS, field])
    strip = pa.ListArray.from_arrays(_uniform_offsets(rows, n_points), _vec3(strips), type=_STRIP)
    arrays = [
        *_time_arrays(t_sim, t_wall),
        pa.ListArray.from_arrays(_uniform_offsets(rows, 1), strip, type=_STRIPS_CELL),
    ]
    rr.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema), recording=stream)


def send_transforms(
    stream,
    schemas: dict,
    entities: Sequence[str],
    t_sim,
    t_wall,
    t: np.ndarray,
    rot: np.ndarray,
    hand: tuple | None = None,
) -> None:
    """Send one transform per row and entity, translations ``t`` (rows, m, 3) and rotations
    ``rot`` (rows, m, 3, 3), for the ``m`` ``entities`` (Transform3D), and with ``hand`` =
    (points entity, strips entity, hands (k, 3), handles (k, 3), lengths (rows,) of 0 or 1)
    a point at each hand and a strip from it to its handle, as one record batch; ``schemas``
    caches the schema."""
    rows = len(t)
    key = ("transforms", tuple(entities), hand is not None)
    schema = schemas.get(key)
    if schema is None:
        fields = []
        for e in entities:
            fields += [
                _field(e, "Transform3D:translation", _VEC3_CELL),
                _field(e, "Transform3D:mat3x3", _MAT3_CELL),
            ]
        if hand is not None:
            fields += [
                _field(hand[0], "Points3D:positions", _VEC3_CELL),
                _field(hand[1], "LineStrips3D:strips", _STRIPS_CELL),
            ]
        schema = schemas[key] = pa.schema([*_INDEX_FIELDS, *fields])
    one = _uniform_offsets(rows, 1)
    mats = np.ascontiguousarray(np.swapaxes(rot, -1, -2), dtype=np.float32)  # column-major
    arrays = _time_arrays(t_sim, t_wall)
    for j in range(len(entities)):
        mat = pa.Array.from_buffers(_FSL9, rows, [None], children=[_buf(_F32, mats[:, j].ravel())])
        arrays += [
            pa.ListArray.from_arrays(one, _vec3(t[:, j]), type=_VEC3_CELL),
            pa.ListArray.from_arrays(one, mat, type=_MAT3_CELL),
        ]
    if hand is not None:
        _, _, hands, handles, lengths = hand
        offs = _offsets(lengths)
        ends = _vec3(np.stack((hands, handles), axis=1))
        strips = pa.ListArray.from_arrays(_uniform_offsets(len(hands), 2), ends, type=_STRIP)
        arrays += [
            pa.ListArray.from_arrays(offs, _vec3(hands), type=_VEC3_CELL),
            pa.ListArray.from_arrays(offs, strips, type=_STRIPS_CELL),
        ]
    rr.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema), recording=stream)
