#!/usr/bin/env python3
"""Rewrites one element of one entry of a remarl checkpoint and recomputes its checksum.

The tests of remarl-train's checkpoint validation use it to craft hostile checkpoints whose
checksum is valid (the layout is documented in include/remarl/train/checkpoint.hpp).

Usage: ckpt_edit.py FILE KEY VALUE [INDEX]   set element INDEX (default 0) of entry KEY
       ckpt_edit.py FILE --list              print every key with its type and shape
"""
import struct
import sys

TYPES = {1: "q", 2: "Q", 3: "f", 4: "d", 5: "B", 6: "s", 7: "i"}
NAMES = {1: "int64", 2: "uint64", 3: "float32", 4: "float64", 5: "uint8", 6: "string", 7: "int32"}


def fnv1a64(data):
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def entries(image):
    """Yields (key, type, rows, cols, offset of the data, element size)."""
    if image[:8] != b"REMARLCK":
        sys.exit("ckpt_edit: not a remarl checkpoint")
    _, count, _ = struct.unpack_from("<IIQ", image, 8)
    pos = 24
    for _ in range(count):
        (klen,) = struct.unpack_from("<H", image, pos)
        key = image[pos + 2:pos + 2 + klen].decode()
        pos += 2 + klen
        t, rows, cols = struct.unpack_from("<BQQ", image, pos)
        pos += 17
        size = 1 if t in (5, 6) else struct.calcsize(TYPES[t])
        yield key, t, rows, cols, pos, size
        pos += rows * cols * size


def main(argv):
    if len(argv) == 3 and argv[2] == "--list":
        image = open(argv[1], "rb").read()
        for key, t, rows, cols, _, _ in entries(image):
            print(f"{key} {NAMES[t]} {rows}x{cols}")
        return 0
    if len(argv) not in (4, 5):
        sys.exit(__doc__)
    path, key, value = argv[1], argv[2], argv[3]
    index = int(argv[4]) if len(argv) == 5 else 0
    image = bytearray(open(path, "rb").read())
    for k, t, rows, cols, offset, size in entries(image):
        if k != key:
            continue
        if t == 6 or index >= rows * cols:
            sys.exit(f"ckpt_edit: entry '{key}' has no element {index} to set")
        v = float(value) if t in (3, 4) else int(value, 0)
        struct.pack_into("<" + TYPES[t], image, offset + index * size, v)
        body = len(image) - 8
        struct.pack_into("<Q", image, body, fnv1a64(image[:body]))
        open(path, "wb").write(image)
        return 0
    sys.exit(f"ckpt_edit: no entry '{key}' in {path}")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
