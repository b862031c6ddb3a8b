"""Shared fixtures of the racer Python tests: the repository root, the racer CLI and helpers.

The module is found through PYTHONPATH (build/python); ctest sets it, by hand:
    PYTHONPATH=build/python python3 -m pytest python/tests
"""
import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def racer_binary():
    path = pathlib.Path(os.environ.get("RACER_BINARY", REPO / "build" / "bin" / "racer"))
    if not path.is_file():
        pytest.skip(f"racer CLI not built at {path} (set RACER_BINARY)")
    return path


@pytest.fixture
def run_cli(racer_binary, repo):
    """Runs `racer ARGS...` from the repository root: (exit code, JSON or None, stderr)."""

    # In a sanitizer build the interpreter runs with the sanitizer runtime preloaded (for the
    # instrumented module); the racer executable links its own and must not inherit it.
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}

    def run(*args):
        proc = subprocess.run([str(racer_binary), *map(str, args)], cwd=repo, env=env,
                              capture_output=True, text=True, timeout=120)
        out = json.loads(proc.stdout) if proc.stdout.strip() else None
        return proc.returncode, out, proc.stderr.strip()

    return run


def read_png16(path):
    """A 16-bit greyscale, non-interlaced PNG (the depth files of datasets/) as uint16 H x W."""
    import struct
    import zlib

    import numpy as np

    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + length
    width, height, bit_depth, colour, _, _, interlace = header
    assert (bit_depth, colour, interlace) == (16, 0, 0), f"{path}: not 16-bit greyscale"
    raw = zlib.decompress(idat)
    stride, bpp = 2 * width, 2
    rows = np.zeros((height, stride), dtype=np.int32)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1)
        line = line.astype(np.int32)
        if kind == 0:
            out = line
        elif kind == 2:
            out = (line + prev) & 0xFF
        else:  # 1 (sub), 3 (average), 4 (Paeth) depend on the left neighbour: byte by byte
            out = np.zeros(stride, dtype=np.int32)
            for x in range(stride):
                a = out[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                if kind == 1:
                    pred = a
                elif kind == 3:
                    pred = (a + b) // 2
                else:
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                out[x] = (line[x] + pred) & 0xFF
        rows[y] = out
        prev = out
    bytes_ = rows.astype(np.uint8).reshape(height, width, 2)
    return (bytes_[:, :, 0].astype(np.uint16) << 8) | bytes_[:, :, 1]
