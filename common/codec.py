"""The stations' own msgpack layout, written and read by compiled kernels.

Every payload a station sends is the same msgpack map with the same keys in the same order,
each number as a float64 (``0xcb`` + 8 bytes) and ``seq`` as a uint64 (``0xcf`` + 8 bytes):
only the value bytes change from message to message. :class:`FixedLayout` holds that map's
bytes with the value slots zeroed (the template), the offset of each slot and a mask of the
value bytes. Encoding is the template with the values written in; decoding checks that every
other byte is the template's (so the keys, types and lengths are right) and reads the values
(finite and within bounds). A payload of any other shape, valid msgpack from another encoder
included, is not this layout: :func:`unpack` says so and the caller takes the general path.
"""

from __future__ import annotations

import math

import numpy as np

from common.jit import kernel

F64, U64 = 0xCB, 0xCF  # msgpack markers of a float64 and a uint64


def _fixstr(text: str) -> bytes:
    raw = text.encode()
    if len(raw) > 31:
        raise ValueError(f"key {text!r} too long for a msgpack fixstr")
    return bytes([0xA0 | len(raw)]) + raw


class FixedLayout:
    """The fixed layout of one message kind: ``v``, ``k`` then ``fields`` (name → "seq",
    "scalar" or "vector" of 3), in that order. ``slots`` lists the value slots in field order
    (seq first), ``offsets`` their byte offsets."""

    def __init__(self, kind: str, version: int, fields: dict[str, str]) -> None:
        if not 0 <= version < 128:
            raise ValueError(f"schema version must be a positive fixint, got {version}")
        n = len(fields) + 2
        if n > 15:
            raise ValueError(f"{n} keys do not fit a msgpack fixmap")
        out = bytearray([0x80 | n])
        out += _fixstr("v") + bytes([version]) + _fixstr("k") + _fixstr(kind)
        offsets, slots = [], []
        for name, shape in fields.items():
            out += _fixstr(name)
            if shape == "seq":
                offsets.append(len(out) + 1)
                slots.append(name)
                out += bytes([U64]) + bytes(8)
            elif shape == "scalar":
                offsets.append(len(out) + 1)
                slots.append(name)
                out += bytes([F64]) + bytes(8)
            elif shape == "vector":
                out += bytes([0x93])  # fixarray of 3
                for i in range(3):
                    offsets.append(len(out) + 1)
                    slots.append(f"{name}[{i}]")
                    out += bytes([F64]) + bytes(8)
            else:
                raise ValueError(f"unknown field shape {shape!r} of {name!r}")
        self.kind = kind
        self.template = np.frombuffer(bytes(out), dtype=np.uint8).copy()
        self.offsets = np.array(offsets, dtype=np.int64)
        self.slots = tuple(slots)
        mask = np.zeros(len(out), dtype=np.bool_)
        for off in offsets:
            mask[off : off + 8] = True
        self.mask = mask

    @property
    def size(self) -> int:
        return len(self.template)


@kernel("void(u1[::1], i8[::1], i8, f8[::1], u1[::1])")
def pack(template, offsets, seq, values, out):
    """``out`` = the template with ``seq`` and ``values`` (field order) written in, big-endian."""
    out[:] = template
    bits = values.view(np.uint64)
    at = offsets[0]
    s = np.uint64(seq)
    for i in range(8):
        out[at + i] = (s >> np.uint64(56 - 8 * i)) & np.uint64(0xFF)
    for k in range(1, offsets.shape[0]):
        at = offsets[k]
        b = bits[k - 1]
        for i in range(8):
            out[at + i] = (b >> np.uint64(56 - 8 * i)) & np.uint64(0xFF)


@kernel("void(f8, in1, in1, in1, f8, f8, f8, f8[::1])")
def teacher_values(t, x, xd, f_h, e_in, e_out, e_in_f, out):
    """A teacher message's values after seq, in field order: t, x, xd, f_h, e_in, e_out,
    e_in_f."""
    out[0] = t
    for i in range(3):
        out[1 + i] = x[i]
        out[4 + i] = xd[i]
        out[7 + i] = f_h[i]
    out[10] = e_in
    out[11] = e_out
    out[12] = e_in_f


@kernel("void(f8, in1, in1, in1, f8, in1, in1, f8, f8, f8, f8[::1])")
def student_values(t, x, xd, f_ext, eta, x_ref, f_ref, omega, e_in, e_out, out):
    """A student message's values after seq, in field order: t, x, xd, f_ext, eta, x_ref,
    f_ref, omega, e_in, e_out."""
    out[0] = t
    for i in range(3):
        out[1 + i] = x[i]
        out[4 + i] = xd[i]
        out[7 + i] = f_ext[i]
        out[11 + i] = x_ref[i]
        out[14 + i] = f_ref[i]
    out[10] = eta
    out[17] = omega
    out[18] = e_in
    out[19] = e_out


@kernel("i8(bytes1, u1[::1], b1[::1], i8[::1], f8[::1], f8[::1], f8[::1])")
def unpack(payload, template, mask, offsets, values, lo, hi):
    """The seq of ``payload`` and its other values (field order) into ``values``, if it is
    this layout with every value finite and within [lo, hi] (per slot after seq); −1 if it is
    not this layout, −2 if a value is out of range (the general path then says which)."""
    n = template.shape[0]
    if payload.shape[0] != n:
        return -1
    for i in range(n):
        if not mask[i] and payload[i] != template[i]:
            return -1
    seq = np.uint64(0)
    at = offsets[0]
    for i in range(8):
        seq = (seq << np.uint64(8)) | np.uint64(payload[at + i])
    if seq >= np.uint64(2**63):
        return -2
    word = np.empty(1, dtype=np.uint64)
    for k in range(1, offsets.shape[0]):
        bits = np.uint64(0)
        at = offsets[k]
        for i in range(8):
            bits = (bits << np.uint64(8)) | np.uint64(payload[at + i])
        word[0] = bits
        v = word.view(np.float64)[0]
        if not (math.isfinite(v) and lo[k - 1] <= v <= hi[k - 1]):
            return -2
        values[k - 1] = v
    return np.int64(seq)
