"""Read the calls and replies of a run.mcap, the compact ones decoded (schemas/WIRE.md, "The
log's compact encoding"): the reference decoder in Python, with numpy.

    python3 read_log.py run.mcap OUT     # writes every call and reply, decoded, into OUT

OUT holds, for each message of a /ROLE/call or /ROLE/reply channel in file order: the topic
(UTF-8) and the CBOR bytes, each preceded by its length as a little-endian uint32. A cbor2
user decodes the bytes with cbor2.loads and a field's data with numpy.frombuffer(b, "<f8").
"""

import struct
import sys
from collections import deque

import numpy as np
from mcap.stream_reader import StreamReader

COMPACT = "dam-compact-cbor"
MIN_EXTRACTED = 64
HISTORY = 32


def varint(buf, at):
    value, shift = 0, 0
    while True:
        b = buf[at]
        at += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if b & 0x80 == 0:
            return value, at


class Skeleton:
    """Walks the CBOR skeleton of a compact message: the original message with the content
    of each byte string of MIN_EXTRACTED bytes or more left out (its head kept). Finds
    where each such string goes, its length and its path (the map keys and array indices
    leading to it, joined by '/')."""

    def __init__(self, buf):
        self.buf, self.at, self.found = buf, 0, []

    def head(self):
        initial = self.buf[self.at]
        self.at += 1
        major, info = initial >> 5, initial & 0x1F
        if info < 24:
            return major, info, info
        if info == 31:
            return major, None, info
        n = {24: 1, 25: 2, 26: 4, 27: 8}[info]
        arg = int.from_bytes(self.buf[self.at:self.at + n], "big")
        self.at += n
        return major, arg, info

    def item(self, path):
        major, arg, info = self.head()
        if major == 2 and arg is not None:
            if arg >= MIN_EXTRACTED:
                self.found.append((self.at, arg, "/".join(path)))
            else:
                self.at += arg
            return None
        if major == 3 and arg is not None:
            text = self.buf[self.at:self.at + arg]
            self.at += arg
            return text.decode("utf-8", "replace")
        if major in (2, 3):  # indefinite: chunks up to a break
            while self.buf[self.at] != 0xFF:
                _, n, _ = self.head()
                self.at += n
            self.at += 1
            return None
        if major == 4:
            i = 0
            while (arg is None and self.buf[self.at] != 0xFF) or (arg is not None and i < arg):
                self.item(path + [str(i)])
                i += 1
            if arg is None:
                self.at += 1
            return None
        if major == 5:
            i = 0
            while (arg is None and self.buf[self.at] != 0xFF) or (arg is not None and i < arg):
                key = self.item(path + ["?"])
                self.item(path + [key if key is not None else "?"])
                i += 1
            if arg is None:
                self.at += 1
            return None
        if major == 6:
            self.item(path)
        return None  # integers, simple values, floats


def unshuffle(stored, width):
    n = len(stored) // width
    if width == 1 or n == 0:
        return bytes(stored)
    body = np.frombuffer(stored[: n * width], dtype=np.uint8).reshape(width, n).T
    return body.tobytes() + bytes(stored[n * width:])


class Decoder:
    def __init__(self):
        self.previous = {}  # (topic, path) -> bytes
        self.history = deque(maxlen=HISTORY)

    def decode(self, topic, compact):
        if compact[0] == 0:  # stored whole
            return bytes(compact[1:])
        if compact[0] != 1:
            raise ValueError(f"compact format version {compact[0]}")
        n, at = varint(compact, 1)
        entries = []
        for _ in range(n):
            mode, width = compact[at], compact[at + 1]
            at += 2
            back = 0
            if mode == 2:
                back, at = varint(compact, at)
            entries.append((mode, width, back))
        skeleton_len, at = varint(compact, at)
        skeleton = compact[at:at + skeleton_len]
        at += skeleton_len
        walker = Skeleton(skeleton)
        walker.item([])
        out, start = bytearray(), 0
        for (where, length, path), (mode, width, back) in zip(walker.found, entries):
            out += skeleton[start:where]
            start = where
            if mode == 2:  # a copy of a byte string `back` large strings ago
                raw = self.history[-back]
            else:
                raw = unshuffle(compact[at:at + length], width)
                at += length
                if mode == 1:  # XOR with the same place's previous string
                    prev = np.frombuffer(self.previous[(topic, path)], dtype=np.uint8)
                    raw = np.bitwise_xor(np.frombuffer(raw, dtype=np.uint8), prev).tobytes()
            out += raw
            self.previous[(topic, path)] = raw
            self.history.append(raw)
        out += skeleton[start:]
        return bytes(out)


def calls_and_replies(log):
    """(topic, CBOR bytes) of the log's calls and replies in file order, compact records
    expanded to the wire's CBOR."""
    decoder = Decoder()
    with open(log, "rb") as f:
        channels = {}
        for record in StreamReader(f, skip_magic=False).records:
            kind = type(record).__name__
            if kind == "Channel":
                channels[record.id] = record
            elif kind == "Message":
                channel = channels[record.channel_id]
                if channel.topic.strip("/").split("/")[-1] not in ("call", "reply"):
                    continue
                data = record.data
                if channel.message_encoding == COMPACT:
                    data = decoder.decode(channel.topic, data)
                yield channel.topic, data


def main(log, out_path):
    with open(out_path, "wb") as out:
        for topic, data in calls_and_replies(log):
            topic = topic.encode()
            out.write(struct.pack("<I", len(topic)) + topic)
            out.write(struct.pack("<I", len(data)) + data)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
