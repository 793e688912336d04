"""CDR serialization of many messages of one type at once, with numpy.

The per-frame messages of a session (Skeleton, Objects) have the same size in every frame: their
strings and sequence lengths are fixed per session. So one template of bytes is laid out from
the type's field definitions in the typestore (never from a second copy of the .msg text), tiled
over the frames, and the per-frame values are copied into their byte columns. The bytes equal
rosbags' serialize_cdr (tests check it); building Python message objects per frame cost about
ten times more.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

from schemas import messages as m

CDR_LE_HEADER = b"\x00\x01\x00\x00"
_DTYPES = {
    "bool": "u1",
    "byte": "u1",
    "char": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "<i2",
    "uint16": "<u2",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
    "float32": "<f4",
    "float64": "<f8",
}


class _Layout:
    """The byte template of one message, and where each per-frame field goes in it."""

    def __init__(self, per_frame: Mapping[str, np.ndarray], constant: Mapping[str, Any]):
        self.per_frame = per_frame
        self.constant = constant
        self.payload = bytearray()
        self.slots: list[tuple[int, np.dtype, str]] = []  # payload offset, dtype, field name

    def _align(self, size: int) -> None:
        self.payload += bytes(-len(self.payload) % size)

    def _uint32(self, value: int) -> None:
        self._align(4)
        self.payload += struct.pack("<I", value)

    def _string(self, text: str) -> None:
        data = text.encode()
        self._uint32(len(data) + 1)
        self.payload += data + b"\0"

    def _value(self, name: str) -> tuple[bool, Any]:
        if name in self.per_frame:
            return True, self.per_frame[name]
        if name in self.constant:
            return False, self.constant[name]
        raise KeyError(f"no value for field {name}")

    def _numbers(self, name: str, dtype: np.dtype, count: int | None) -> None:
        """A primitive (count None), or `count` primitives of a sequence after its length."""
        varies, value = self._value(name)
        if count is not None:
            self._uint32(count)
        if count != 0:
            self._align(dtype.itemsize)
        if varies:
            self.slots.append((len(self.payload), dtype, name))
            self.payload += bytes(dtype.itemsize * (1 if count is None else count))
        else:
            self.payload += np.asarray(value, dtype=dtype).tobytes()

    def message(self, typename: str, prefix: str = "") -> None:
        for field_name, desc in m.typestore().fielddefs[typename][1]:
            name = prefix + field_name
            if desc[0] == Nodetype.NAME:
                self.message(desc[1], name + ".")
            elif desc[0] == Nodetype.BASE and desc[1][0] == "string":
                self._string(self._value(name)[1])
            elif desc[0] == Nodetype.BASE:
                self._numbers(name, np.dtype(_DTYPES[desc[1][0]]), None)
            elif desc[0] == Nodetype.SEQUENCE and desc[1][0][0] == Nodetype.BASE and desc[1][0][1][0] == "string":
                strings = self._value(name)[1]
                self._uint32(len(strings))
                for text in strings:
                    self._string(text)
            elif desc[0] == Nodetype.SEQUENCE and desc[1][0][0] == Nodetype.BASE:
                varies, value = self._value(name)
                count = np.shape(value)[1] if varies else len(value)
                self._numbers(name, np.dtype(_DTYPES[desc[1][0][1][0]]), count)
            else:
                raise NotImplementedError(
                    f"{typename}.{field_name}: only primitives, strings, nested messages and their sequences"
                )


def serialize_batch(
    typename: str, n: int, per_frame: Mapping[str, np.ndarray], constant: Mapping[str, Any]
) -> list[bytes]:
    """n CDR messages of `typename`. Field names are dotted for nested messages
    ("header.stamp.sec"); per_frame values have n rows (n x length for sequences), constant values
    are the same in every message (strings and string sequences must be constant)."""
    layout = _Layout(per_frame, constant)
    layout.message(typename)
    template = np.frombuffer(CDR_LE_HEADER + bytes(layout.payload), dtype=np.uint8)
    rows = np.tile(template, (n, 1))
    for offset, dtype, name in layout.slots:
        values = np.ascontiguousarray(np.asarray(per_frame[name]).reshape(n, -1), dtype=dtype)
        start = len(CDR_LE_HEADER) + offset
        rows[:, start : start + values.shape[1] * dtype.itemsize] = values.view(np.uint8)
    return [row.tobytes() for row in rows]


def stamp_fields(stamps_ns: np.ndarray) -> dict[str, np.ndarray]:
    """header.stamp.sec / .nanosec of nanosecond stamps."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    return {"header.stamp.sec": stamps // 1_000_000_000, "header.stamp.nanosec": stamps % 1_000_000_000}
