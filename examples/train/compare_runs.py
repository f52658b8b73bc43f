#!/usr/bin/env python3
"""Compares two remarl-train run directories: metrics.csv rows (every column but wall_seconds)
and the learner state in checkpoints/latest.ckpt (every session/ entry, byte for byte).

Usage: compare_runs.py RUN_A RUN_B [--expect-key SUBSTRING]... [--label TEXT]
Exit 1 with the differences printed when they differ. Used by kill_resume_test.sh and
mpi_test.sh (the checkpoint reader is independent of the C++ one: it follows the layout
documented in include/remarl/train/checkpoint.hpp)."""
import argparse
import struct
import sys


def rows(path):
    lines = open(path + "/metrics.csv").read().splitlines()
    head = lines[0].split(",")
    w = head.index("wall_seconds")
    return [",".join(f for i, f in enumerate(l.split(",")) if i != w) for l in lines]


def entries(path):
    b = open(path + "/checkpoints/latest.ckpt", "rb").read()
    assert b[:8] == b"REMARLCK", path
    _version, count, _payload = struct.unpack_from("<IIQ", b, 8)
    pos, out = 24, {}
    sizes = {1: 8, 2: 8, 3: 4, 4: 8, 5: 1, 6: 1, 7: 4}
    for _ in range(count):
        (klen,) = struct.unpack_from("<H", b, pos)
        pos += 2
        key = b[pos:pos + klen].decode()
        pos += klen
        t, r, c = struct.unpack_from("<BQQ", b, pos)
        pos += 17
        n = r * c * sizes[t]
        out[key] = b[pos:pos + n]
        pos += n
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--expect-key", action="append", default=[])
    ap.add_argument("--min-rows", type=int, default=2)
    ap.add_argument("--label", default="compare_runs")
    o = ap.parse_args()
    a, b = rows(o.a), rows(o.b)
    assert len(a) > o.min_rows, a
    if a != b:
        print(f"{o.label}: metrics differ:\n" + "\n".join(a) + "\n---\n" + "\n".join(b))
        sys.exit(1)
    ea, eb = entries(o.a), entries(o.b)
    keys = [k for k in ea if k.startswith("session/")]
    assert len(keys) >= 8, keys
    for want in o.expect_key:
        assert any(want in k for k in keys), (want, keys)
    bad = [k for k in keys if ea[k] != eb.get(k)]
    if bad:
        print(f"{o.label}: final learner state differs in", bad)
        sys.exit(1)
    print(f"{o.label}: {len(a) - 1} metrics rows and {len(keys)} learner entries identical")


if __name__ == "__main__":
    main()
