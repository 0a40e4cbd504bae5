"""Mutated interchange files for the converters' readers (``python -m conformance.fuzz
--target readers``): glTF JSON and GLB binary chunks, OBJ text, ``.npz`` array headers
and tar headers.

Seeds are small files made by code (a four-frame animated grid written by each
converter), plus any ``--seeds`` files of those kinds.  Each mutation keeps the file
recognisable (the suffix, mostly the structure) so that it reaches the reader's checks:
JSON values replaced by extremes or wrong types, fields removed, deep nesting; numbers
in OBJ lines made huge, negative or non-finite, lines cut, bytes flipped; ``.npy``
header shapes and dtypes rewritten; tar size, type and link fields rewritten (with the
header checksum recomputed).  Input ``i`` is ``(suffix, bytes)``, a function of
``(seed, i)`` only.
"""

from __future__ import annotations

import io
import json
import os
import random
import re
import struct
import tarfile
import tempfile
import zipfile
from pathlib import Path

import numpy as np

import meshseq_converters
from meshseq_format.limits import Limits
from meshseq_format.model import MeshSequence

SUFFIXES = (".gltf", ".glb", ".obj", ".npz", ".tar", ".pc2")
_EXTREMES = [0, -1, 1, 2 ** 31, 2 ** 32 + 3, 2 ** 63, -(2 ** 63), 1e308, -1e308, 0.5, "x", None, [], {}, True,
             [0] * 20, "../../../../etc/passwd", "/dev/zero", "data:,", "%2e%2e/secret"]


def seed_sequence() -> MeshSequence:
    """A 3 x 3 grid of vertices, 8 triangles, 4 frames of a wave."""
    xs, ys = np.meshgrid(np.arange(3.0), np.arange(3.0))
    base = np.stack([xs.ravel(), ys.ravel(), np.zeros(9)], axis=1)
    frames = np.stack([base + [0, 0, 0.1 * t] * np.sin(base[:, :1] + t) for t in range(4)]).astype(np.float32)
    faces = [(r * 3 + c, r * 3 + c + 1, r * 3 + c + 4) for r in range(2) for c in range(2)]
    faces += [(r * 3 + c, r * 3 + c + 4, r * 3 + c + 3) for r in range(2) for c in range(2)]
    return MeshSequence(frames, np.array(faces), name="seed")


def seed_files(extra: list[str] = ()) -> list[tuple[str, bytes]]:
    """(suffix, bytes) of the generated seeds and of the ``extra`` files."""
    seq = seed_sequence()
    seeds = []
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".gltf", ".glb", ".npz", ".pc2"):
            path = os.path.join(tmp, "seed" + suffix)
            meshseq_converters.save(seq, path)
            seeds.append((suffix, Path(path).read_bytes()))
        meshseq_converters.save(seq, os.path.join(tmp, "frames") + os.sep)
        names = sorted(os.listdir(os.path.join(tmp, "frames")))
        seeds.append((".obj", Path(tmp, "frames", names[1]).read_bytes()))
        raw = io.BytesIO()
        with tarfile.open(fileobj=raw, mode="w") as tar:
            for name in names:
                tar.add(os.path.join(tmp, "frames", name), arcname=f"seq/{name}")
        seeds.append((".tar", raw.getvalue()))
    for path in extra:
        suffix = next((s for s in SUFFIXES if path.lower().endswith(s)), None)
        if suffix is not None:
            seeds.append((suffix, Path(path).read_bytes()))
    return seeds


def mutated_file(seeds: list[tuple[str, bytes]], rng: random.Random) -> tuple[str, bytes]:
    suffix, data = rng.choice(seeds)
    mutate = {".gltf": _gltf_text, ".glb": _glb, ".obj": _obj, ".npz": _npz, ".tar": _tar}.get(suffix, _bytes)
    for _ in range(rng.choice((1, 1, 2, 3))):
        data = mutate(data, rng)
    return suffix, data


def load_file(suffix: str, data: bytes, folder: str, base: str, limits: Limits | None = None) -> None:
    """Write the input into ``folder`` and read it as the registry does (a PC2 onto ``base``)."""
    path = os.path.join(folder, "input" + suffix)
    with open(path, "wb") as f:
        f.write(data)
    options = {"base": base} if suffix == ".pc2" else {}
    meshseq_converters.load(path, limits=limits, **options)


# ---------------------------------------------------------------- mutations

def _bytes(data: bytes, rng: random.Random) -> bytes:
    """Flip, insert, delete or cut at a random place."""
    buf = bytearray(data)
    if not buf:
        return bytes(rng.randrange(256) for _ in range(8))
    at = rng.randrange(len(buf))
    choice = rng.randrange(4)
    if choice == 0:
        buf[at] = rng.randrange(256)
    elif choice == 1:
        buf[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    elif choice == 2:
        del buf[at:at + rng.randint(1, 16)]
    else:
        del buf[at:]
    return bytes(buf)


def _json_mutation(document, rng: random.Random):
    """One value somewhere in the document replaced, removed or nested deep."""
    paths = []
    stack = [((), document)]
    while stack:
        path, node = stack.pop()
        children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for key, child in children:
            paths.append(path + (key,))
            if len(paths) < 5000:
                stack.append((path + (key,), child))
    if not paths:
        return document
    path = rng.choice(paths)
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    choice = rng.randrange(5)
    if choice == 0 and isinstance(parent, dict):
        del parent[path[-1]]
    elif choice == 1:
        nested: object = 0
        for _ in range(rng.choice((10, 100, 500))):   # json.dumps itself recurses
            nested = [nested]
        parent[path[-1]] = nested
    elif choice == 2 and isinstance(parent[path[-1]], (int, float)) and not isinstance(parent[path[-1]], bool):
        parent[path[-1]] = parent[path[-1]] * rng.choice((-1, 2, 1000, 10 ** 9)) + rng.choice((0, 1, -1))
    else:
        parent[path[-1]] = rng.choice(_EXTREMES)
    return document


def _gltf_text(data: bytes, rng: random.Random) -> bytes:
    try:
        document = json.loads(data)
    except (ValueError, RecursionError):
        return _bytes(data, rng)
    if rng.random() < 0.1:
        return _bytes(data, rng)
    try:
        return json.dumps(_json_mutation(document, rng)).encode()
    except RecursionError:   # nested past what json.dumps can write: cut it instead
        return _bytes(data, rng)


def _glb(data: bytes, rng: random.Random) -> bytes:
    """The JSON chunk mutated as JSON (lengths kept consistent), or the binary chunk or a
    header field as bytes."""
    if len(data) < 20 or rng.random() < 0.3:
        return _bytes(data, rng)
    (json_length,) = struct.unpack_from("<I", data, 12)
    text, rest = data[20:20 + json_length], data[20 + json_length:]
    if rng.random() < 0.6:
        try:
            document = json.loads(text)
        except (ValueError, RecursionError):
            return _bytes(data, rng)
        try:
            text = json.dumps(_json_mutation(document, rng)).encode()
        except RecursionError:   # nested past what json.dumps can write: cut it instead
            return _bytes(data, rng)
        text += b" " * (-len(text) % 4)
    else:
        rest = _bytes(rest, rng) if rest else rest
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


_NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")


def _obj(data: bytes, rng: random.Random) -> bytes:
    if rng.random() < 0.3:
        return _bytes(data, rng)
    numbers = list(_NUMBER.finditer(data))
    if not numbers:
        return _bytes(data, rng)
    m = rng.choice(numbers)
    new = rng.choice([b"99999999999999999999999", b"-99999999", b"0", b"nan", b"inf", b"1e39", b"-0", b"x",
                      b"\x1b[2J", b"1/2/3", b"", b"4 5 6 7 8"])
    return data[:m.start()] + new + data[m.end():]


def _npz(data: bytes, rng: random.Random) -> bytes:
    """One ``.npy`` member's header rewritten (shape, dtype, order), stored uncompressed
    or deflated; or the zip bytes mutated."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = {name: archive.read(name) for name in archive.namelist()}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, NotImplementedError):
        return _bytes(data, rng)
    if not members or rng.random() < 0.2:
        return _bytes(data, rng)
    name = rng.choice(sorted(members))
    member = members[name]
    if member.startswith(b"\x93NUMPY") and len(member) > 10:
        (length,) = struct.unpack_from("<H", member, 8)
        header = member[10:10 + length].decode("latin1")
        replacement = rng.choice([
            "'shape': (1000000, 1000000, 3)", "'shape': (4, 9, 3)", "'shape': (-1, 3)", "'shape': ()",
            "'shape': (4, 9)", "'shape': (2 ** 40,)", "'descr': '|O'", "'descr': '<f8'", "'descr': '<U99999999'",
            "'fortran_order': True", "'shape': (4, 9, 3, 1)"])
        key = replacement.split(":")[0]
        header = re.sub(re.escape(key) + r": [^,}]*(\([^)]*\))?", replacement, header, count=1)
        header = header.rstrip() + "\n"
        member = member[:8] + struct.pack("<H", len(header)) + header.encode("latin1") + member[10 + length:]
        if rng.random() < 0.3:
            member = member[:rng.randrange(len(member))]
        members[name] = member
    raw = io.BytesIO()
    compression = rng.choice((zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED))
    with zipfile.ZipFile(raw, "w", compression) as archive:
        for key, value in members.items():
            archive.writestr(key, value)
    return raw.getvalue()


def _tar(data: bytes, rng: random.Random) -> bytes:
    """A header field of one member rewritten, the header checksum recomputed."""
    headers = [i for i in range(0, len(data) - 512, 512) if data[i + 257:i + 262] == b"ustar"]
    if not headers or rng.random() < 0.2:
        return _bytes(data, rng)
    at = rng.choice(headers)
    header = bytearray(data[at:at + 512])
    field = rng.choice(("size", "type", "link", "name", "dup"))
    if field == "size":
        header[124:136] = rng.choice((b"77777777777\0", b"00000000000\0", b"00000001000\0", b"\x80" + bytes(10)
                                      + b"\x05"))
    elif field == "type":
        header[156:157] = rng.choice((b"1", b"2", b"3", b"5", b"S", b"L", b"x", b"g"))
    elif field == "link":
        header[157:257] = rng.choice((b"../../etc/passwd", b"/etc/passwd", b"seq/frame_0.obj", b"frame_1.obj",
                                      b"seq/missing.obj")).ljust(100, b"\0")
        header[156:157] = rng.choice((b"1", b"2"))
    elif field == "name":
        header[0:100] = rng.choice((b"../x.obj", b"/abs.obj", b"seq/frame_0.obj", b".hidden.obj",
                                    b"seq/\x1b[2J.obj")).ljust(100, b"\0")
    else:   # the member appended again before the end-of-archive blocks
        end = data.rfind(b"\0" * 1024)
        end = len(data) if end < 0 else end
        try:
            member_end = at + 512 + (int(header[124:135].strip(b"\0 ") or b"0", 8) + 511) // 512 * 512
        except ValueError:
            return _bytes(data, rng)
        return data[:end] + data[at:member_end] + data[end:]
    header[148:156] = b" " * 8
    header[148:156] = f"{sum(header):06o}\0 ".encode()
    return data[:at] + bytes(header) + data[at + 512:]
