"""Just enough protobuf reading to check the stamps of foxglove messages (no protobuf package)."""

from __future__ import annotations


def _varint(data: bytes, at: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[at]
        value, shift, at = value | (byte & 0x7F) << shift, shift + 7, at + 1
        if not byte & 0x80:
            return value, at


def stamp_seconds(payload: bytes) -> int:
    """The seconds of the timestamp in protobuf field 1 of a foxglove.Log / FrameTransform payload."""
    assert payload[0] == 0x0A  # field 1, length-delimited: the google.protobuf.Timestamp
    length, at = _varint(payload, 1)
    inner = payload[at:at + length]
    return _varint(inner, 1)[0] if inner and inner[0] == 0x08 else 0
