"""A declared Zenoh publisher bound to the message types of one key.

Like an rclpy publisher, it takes only the types it was declared with: any other message is a
``TypeError`` naming the key, the expected and the given type, raised before anything is sent.
"""

from __future__ import annotations

from typing import Generic, TypeVar

import zenoh

from bridge import messages as m

M = TypeVar("M", bound=m.Message)


class Publisher(Generic[M]):
    """Publishes messages of ``carries`` on ``key``; the encoding names each one's type."""

    def __init__(self, *, pub: zenoh.Publisher, key: str, carries: tuple[type[M], ...]) -> None:
        self._pub = pub
        self.key = key
        self.carries = carries
        self._encodings: dict[type, zenoh.Encoding] = {
            kind: zenoh.Encoding(m.encoding_of(kind)) for kind in carries
        }

    def put(self, msg: M) -> None:
        """Encode and publish msg (application/json;<Name>); TypeError if it is not of a carried type."""
        encoding = self._encodings.get(type(msg))
        if encoding is None:
            expected = " | ".join(kind.__name__ for kind in self.carries)
            raise TypeError(f"publisher on {self.key} takes {expected}, not {type(msg).__name__}")
        self._pub.put(m.encode(msg), encoding=encoding)

    @property
    def matching(self) -> bool:
        """Whether some subscriber (in any process of the network) would receive a put now."""
        return matching(self._pub)


def matching(pub: zenoh.Publisher) -> bool:
    """Whether some subscriber (in any process of the network) would receive a put on pub now."""
    return bool(pub.matching_status.matching)  # type: ignore[attr-defined]  # the stub says bool; it is a MatchingStatus
