#!/usr/bin/env python3
"""Writes a copy of a checkpoint with every element of one entry set to one value: the hostile
checkpoints of tests/fuzz/findings/ and regressions/ are kept as such recipes (a few bytes each)
rather than as copies of the seed checkpoints they change.

Usage: set_entry.py BASE.ckpt KEY FORMAT VALUE OUT.ckpt
  FORMAT is a struct format of one element ('<i' int32, '<q' int64, '<Q' uint64, '<f' float32,
  '<d' float64, '<B' uint8); VALUE is a number (int for integer formats; 'nan', 'inf', '1e18'
  for floats). The checksum is recomputed, so the result passes the file-level checks.
  A recipe file holds the four first arguments on one line (BASE relative to tests/fuzz/corpus/
  of the target); `set_entry.py --recipe FILE CORPUS_DIR OUT.ckpt` applies one.
"""
import struct
import sys

SIZES = {1: 8, 2: 8, 3: 4, 4: 8, 5: 1, 6: 1, 7: 4}


def set_entry(base, key, fmt, value, out):
    b = bytearray(open(base, "rb").read())
    count = struct.unpack_from("<I", b, 12)[0]
    pos, hit = 24, False
    for _ in range(count):
        klen = struct.unpack_from("<H", b, pos)[0]
        k = b[pos + 2:pos + 2 + klen].decode()
        pos += 2 + klen
        t, rows, cols = struct.unpack_from("<BQQ", b, pos)
        pos += 17
        if k == key:
            hit = True
            for j in range(rows * cols):
                struct.pack_into(fmt, b, pos + struct.calcsize(fmt) * j, value)
        pos += rows * cols * SIZES[t]
    if not hit:
        sys.exit(f"set_entry.py: {base} has no entry {key}")
    h = 0xCBF29CE484222325
    for byte in b[:-8]:
        h = ((h ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    struct.pack_into("<Q", b, len(b) - 8, h)
    open(out, "wb").write(b)


def main(argv):
    if argv[0] == "--recipe":
        base, key, fmt, value = open(argv[1]).read().split()
        base = f"{argv[2]}/{base}"
        out = argv[3]
    else:
        base, key, fmt, value, out = argv
    number = float(value) if fmt[-1] in "fd" else int(value, 0)
    set_entry(base, key, fmt, number, out)


if __name__ == "__main__":
    main(sys.argv[1:])
