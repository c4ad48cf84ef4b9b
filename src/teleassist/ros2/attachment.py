"""The attachment rmw_zenoh puts on every published sample: sequence number, source timestamp, publisher gid.

Layout: Zenoh's own serialization (zenoh-ext) of the tuple
``(int64 sequence_number, int64 source_timestamp_ns, uint8[16] gid)``: two
little-endian int64 and the gid as a sequence (a LEB128 length, 0x10, then
16 bytes), 33 bytes in all. :func:`zenoh.ext.z_serialize` writes it, so the
byte format is Zenoh's, not ours. This is the layout rmw_zenoh's
``AttachmentData`` serialises on Jazzy with Zenoh 1.x as far as can be
checked from here: an independent client that interoperates with it
(zenoh-ros2-sdk 0.1.8) writes the same 33 bytes. It has not been checked
against rmw_zenoh's source, and older rmw_zenoh releases wrote a keyed map
instead; treat it as unverified until a live rmw_zenoh peer has read it.

Sequence numbers start at 1 and count the publisher's samples; the gid is
16 bytes that stay the same for the publisher's lifetime.
"""

from __future__ import annotations

import hashlib

import msgspec

GID_SIZE = 16
"""RMW_GID_STORAGE_SIZE on Jazzy and later."""
_INT64 = (-(2**63), 2**63 - 1)


class Attachment(msgspec.Struct, frozen=True, kw_only=True):
    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def __post_init__(self) -> None:
        for name in ("sequence_number", "source_timestamp_ns"):
            value = getattr(self, name)
            if not _INT64[0] <= value <= _INT64[1]:
                raise ValueError(f"attachment {name} {value} does not fit an int64")
        if len(self.gid) != GID_SIZE:
            raise ValueError(f"publisher gid must be {GID_SIZE} bytes (got {len(self.gid)})")

    def encode(self) -> bytes:
        from zenoh.ext import Int64, z_serialize

        return z_serialize((Int64(self.sequence_number), Int64(self.source_timestamp_ns), bytes(self.gid))).to_bytes()

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """The attachment of a received sample; ValueError when it is not one."""
        from zenoh import ZBytes
        from zenoh.ext import Int64, ZDeserializeError, z_deserialize

        try:
            seq, ts, gid = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(bytes(data)))
        except ZDeserializeError as exc:
            raise ValueError(f"not an rmw_zenoh attachment ({len(data)} bytes): {exc}") from None
        out = cls(sequence_number=seq, source_timestamp_ns=ts, gid=gid)
        if len(out.encode()) != len(data):
            raise ValueError(f"not an rmw_zenoh attachment: {len(data)} bytes where one takes {len(out.encode())}")
        return out


def publisher_gid(token: str) -> bytes:
    """A stable 16-byte gid for the publisher whose liveliness token is ``token`` (the first bytes of its SHA-256)."""
    return hashlib.sha256(token.encode()).digest()[:GID_SIZE]


class PublisherStamp:
    """Numbers one publisher's samples: :meth:`next` gives the attachment of the next one (no I/O; the host passes the clock)."""

    def __init__(self, gid: bytes) -> None:
        self.gid = bytes(gid)
        self.sequence_number = 0
        Attachment(sequence_number=1, source_timestamp_ns=0, gid=self.gid)  # validates the gid now, not at the first sample

    def next(self, now_ns: int) -> bytes:
        self.sequence_number += 1
        return Attachment(sequence_number=self.sequence_number, source_timestamp_ns=now_ns, gid=self.gid).encode()
