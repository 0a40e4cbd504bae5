"""Streams built symbol by symbol, for the conformance cases that no encoder writes.

The cases of the refusal rules and of the limits need streams that break exactly one
rule at a chosen place: a HEAD with chosen fields, a connectivity payload whose
traversal walks up to the budget, a residual with a 49-bit prefix.  The writers here
follow the decoding process of the spec step by step (sections 3.1, 5.2, 8.3), coding
with ``meshseq_format``'s range encoder; the cases they make are checked by decoding
them with both decoders, so a wrong writer gives a case the decoders refuse to agree on.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from meshseq_format import container
from meshseq_format.bytesio import ByteWriter
from meshseq_format.rangecoder import BitEncoder, new_probs

from .reference import connectivity as ref_conn
from .reference.errors import ReferenceDecodeError


def varuints(*values: int) -> bytes:
    w = ByteWriter()
    for value in values:
        w.varuint(value)
    return w.getvalue()


@dataclass(frozen=True)
class Head:
    """The fields of a HEAD payload (spec 3.1)."""

    n_vertices: int
    n_faces: int
    n_frames: int
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    step: float = 1.0
    bits: int = 16
    fps: float = 25.0
    keyframe_interval: int = 0

    def payload(self) -> bytes:
        return (varuints(self.n_vertices, self.n_faces, self.n_frames) + bytes([self.bits])
                + struct.pack("<4d", *self.origin, self.step) + b"\x00" + struct.pack("<d", self.fps)
                + varuints(self.keyframe_interval))


def stream(head: Head, conn: bytes, segms: list[bytes], pred: bytes = b"\x0c\x00",
           firsts: list[int] | None = None) -> bytes:
    """A 1.0 stream in the writers' chunk order; FIDX from ``firsts`` (default one segment)."""
    firsts = [0] if firsts is None else firsts
    req = container.FLAG_REQUIRED
    chunks = [(b"HEAD", req, head.payload()), (b"CONN", req, conn), (b"PRED", req, pred),
              (b"FIDX", req, varuints(len(firsts), *firsts))]
    return container.pack(chunks + [(b"SEGM", req, s) for s in segms])


def pred_payload(entries: dict[int, list[int]]) -> bytes:
    """PRED (spec 3.3) from ``{key: weights}``, keys in increasing order."""
    w = ByteWriter()
    w.u8(12)
    w.varuint(len(entries))
    for key in sorted(entries):
        w.varuint(key >> 28)
        w.varuint(key & ((1 << 28) - 1))
        for weight in entries[key]:
            w.svarint(weight)
    return w.getvalue()


# ---------------------------------------------------------------- connectivity symbols (5.2)

class ConnWriter:
    """Writes the symbol codes of spec 5.2 with their own fresh probability tables."""

    def __init__(self) -> None:
        self.enc = BitEncoder()
        self.tables: dict[str, np.ndarray] = {}
        self.valence_context = 1

    def bit(self, table: str, index: int, bit: int, size: int = 32) -> None:
        probs = self.tables.setdefault(table, new_probs(size))
        self.enc.bit(probs, index, bit)

    def eg(self, table: str, value: int, prefix: int | None = None) -> None:
        """``EG(T)`` of ``value``; with ``prefix``, that many one-decisions and nothing more."""
        n = (value + 1).bit_length() - 1 if prefix is None else prefix
        for i in range(n):
            self.bit(table, min(i, 31), 1)
        if prefix is None:
            self.bit(table, min(n, 31), 0)
            self.enc.direct(value + 1 - (1 << n), n)

    def valence(self, valence: int) -> None:
        v = min(valence - 2, 15)
        node, base = 1, 16 * self.valence_context
        for shift in (3, 2, 1, 0):
            b = (v >> shift) & 1
            self.bit("VALENCE", base + node, b, 48)
            node = 2 * node + b
        if v == 15:
            self.eg("VALENCE_TAIL", valence - 17)
        self.valence_context = 0 if valence < 6 else (1 if valence == 6 else 2)

    def op(self, ctx: int, op: str) -> None:
        rank = ("ADD", "DUMMY", "SPLIT", "MERGE").index(op)
        for i in range(min(rank + 1, 3)):
            self.bit("OP", 3 * ctx + i, int(i < rank), 6)

    def payload(self, flags: int = 0) -> bytes:
        return bytes([flags]) + self.enc.finish()


class _Choice(Exception):
    """The scripted traversal reached the end of its script."""


class WalkingTraversal(ref_conn.Traversal):
    """The reference decoder's traversal (sections 5.3, 5.4), fed with symbols chosen
    here instead of decoded ones, each written by a ``ConnWriter`` as it is used.

    The script: one component whose start triangle has vertices of large valence; a fan
    of ``fan`` ADDs around the focus; then SPLITs at half the current list and MERGEs
    back at half the stacked list, which walk about half a list each, until the walk
    budget is ``budget - walked`` steps away.  Then one last walk of exactly that many
    steps (``overshoot = 0``) or one more (``overshoot = 1``); then a MERGE with a depth
    beyond the stack (corrupt, reached only when the budget was not exceeded)."""

    def __init__(self, V: int, F: int, fan: int, overshoot: int) -> None:
        self.writer = ConnWriter()
        super().__init__(rc=None, t=ref_conn.Tables(), V=V, F=F)
        self.fan, self.overshoot = fan, overshoot
        self.script = self._script()
        self.pending: list[int] = []

    # symbol readers replaced by the script ------------------------------------------
    def VALENCE(self) -> int:
        value = self.pending.pop(0)
        self.writer.valence(value)
        self.valence_context = self.writer.valence_context
        return value

    def EG(self, T) -> int:
        name = next(k for k, v in vars(self.t).items() if v is T)
        value = self.pending.pop(0)
        self.writer.eg(name, value)
        return value

    def OP(self, ctx: int) -> str:
        op, self.pending = next(self.script)
        self.writer.op(ctx, op)
        return op

    # the script ----------------------------------------------------------------------
    def _peek(self, start, offset: int, n: int):
        """The slot WALK would reach, without counting the steps."""
        s = start
        for _ in range(offset if offset <= n - offset else n - offset):
            s = s.nxt if offset <= n - offset else s.prv
        return s

    def _target(self, start, n: int, walks: list[int], lowest: int):
        """The first offset (from ``lowest`` up) whose walk is one of ``walks`` and whose slot
        can be joined to the focus: another vertex than the focus and its predecessor,
        with room for a few more edges on both sides."""
        f = self.cur.head
        for walk in walks:
            for offset in (walk, n - walk):
                if lowest <= offset < n:
                    s = self._peek(start, offset, n)
                    if s.vert not in (f.vert, f.prv.vert) and s.free >= 8:
                        return offset, (s.free - 2) // 2
        raise AssertionError("no slot to walk to")

    def _script(self):
        for _ in range(self.fan):
            yield "ADD", [5000]
        while True:
            n, left = self.cur.length, self.budget - self.walked
            final = left <= n // 2
            walks = [max(left + self.overshoot, 2)] if final else list(range(n // 2, 2, -1))
            offset, free_a = self._target(self.cur.head, n, walks, 2)
            yield "SPLIT", [offset - 2, free_a]
            if final:
                break
            h, m = self.stack[-1].head, self.stack[-1].length
            left = self.budget - self.walked
            final = left <= m // 2
            walks = [left + self.overshoot] if final else [w for w in range(m // 2, 0, -1) if left - w != 1]
            offset, free_a = self._target(h, m, walks, 0)
            yield "MERGE", [0, offset, free_a]
            if final:
                break
        yield "MERGE", [len(self.stack), 0, 0]
        raise _Choice

    def conn(self) -> bytes:
        """Run the script; the CONN payload of the symbols it used."""
        self.writer.bit("COMPONENT", 0, 1, 1)
        self.pending = [40000, 5000, 5000]
        try:
            d0, d1, d2 = self.VALENCE(), self.VALENCE(), self.VALENCE()
            a, b, c = self.NEW_REAL(-1), self.NEW_REAL(0), self.NEW_REAL(0)
            s0, s1, s2 = ref_conn.Slot(a, d0 - 2), ref_conn.Slot(b, d1 - 2), ref_conn.Slot(c, d2 - 2)
            s0.nxt, s1.nxt, s2.nxt = s1, s2, s0
            s0.prv, s1.prv, s2.prv = s2, s0, s1
            self.faces.append((a, b, c))
            self.cur = ref_conn.ActiveList(s0, 3)
            self.CLOSE([s0, s1, s2])
            while self.cur.length > 0:
                f = self.cur.head
                ctx = 0 if f.free == 1 else 1
                op = self.OP(ctx)
                if op == "ADD":
                    x = self.NEW_REAL(f.prv.vert if f.prv.vert >= 0 else f.vert)
                    self.INSERT(x, self.VALENCE())
                elif op == "SPLIT":
                    offset = self.EG(self.t.OFFSET) + 2
                    self.SPLIT(offset, self.EG(self.t.FREE_A))
                else:
                    depth, offset = self.EG(self.t.DEPTH), self.EG(self.t.OFFSET)
                    self.MERGE(depth, offset, self.EG(self.t.FREE_A))
                assert len(self.faces) <= 4 * self.F, "the script emits more faces than 4F"
        except (_Choice, ReferenceDecodeError):
            pass
        return self.writer.payload()


# ---------------------------------------------------------------- residual components (8.3)

#: Table offsets of spec 8.1.
ZERO, SIGN, PREFIX, MANTISSA = 0, 50, 155, 2555
#: The contexts (8.2) of every component of a vertex with no neighbours and zero ``prev``.
LONE = dict(m=45, sv=0, pv=0, sp=0, lean=0, pc=0)


def lone_component(enc: BitEncoder, probs: np.ndarray, magnitude: int, prefix_ones: int | None = None) -> None:
    """Code one positive component of a vertex with the ``LONE`` contexts, by the
    binarisation of 8.3 without its limits: ``magnitude`` with its bit length, or (with
    ``prefix_ones``) the zero flag, the sign and that many one-decisions of the prefix only."""
    c = LONE
    enc.bit(probs, ZERO + c["m"], 1)
    enc.bit(probs, SIGN + ((c["sv"] + 3) * 5 + c["pv"] + 2) * 3 + c["sp"] + 1, 0)
    agree = c["lean"] + 1
    n = magnitude.bit_length()
    ones = n - 1 if prefix_ones is None else prefix_ones
    for i in range(ones):
        enc.bit(probs, PREFIX + (c["m"] * 3 + agree) * 16 + min(i, 15), 1)
    if prefix_ones is not None:
        return
    enc.bit(probs, PREFIX + (c["m"] * 3 + agree) * 16 + min(n - 1, 15), 0)
    if n >= 2:
        base = MANTISSA + (c["pc"] * 16 + min(n - 2, 15)) * 3
        b1 = (magnitude >> (n - 2)) & 1
        enc.bit(probs, base, b1)
        if n >= 3:
            enc.bit(probs, base + 1 + b1, (magnitude >> (n - 3)) & 1)
            enc.direct(magnitude & ((1 << (n - 3)) - 1), n - 3)
