"""The adaptive binary range decoder of spec section 7."""

from .errors import corrupt


class Probs:
    """A table of adaptive probabilities, all 2048 at the start (sections 5.2, 7, 8.1)."""

    def __init__(self, size: int) -> None:
        self.p = [2048] * size


class TwoRateProbs:
    """Section 16.2: a table of two-rate variables ``(a, b, n)``, all ``(32768, 32768, 0)``
    at the start."""

    def __init__(self, size: int) -> None:
        self.a = [32768] * size
        self.b = [32768] * size
        self.n = [0] * size


class RangeDecoder:
    """Section 7: ``init``, ``normalise``, ``decode_bit``, ``decode_direct``."""

    def __init__(self, coded: bytes) -> None:
        """Section 7, ``init()``."""
        self.coded = bytes(coded)
        self.pos = 0
        self.range = 0xFFFFFFFF
        self.code = 0
        for _ in range(4):
            self.code = (self.code << 8) | self.byte()

    def byte(self) -> int:
        """Section 7, ``byte()``: the next byte; none left makes the stream corrupt."""
        if self.pos >= len(self.coded):
            raise corrupt("range decoder needs a byte beyond the end of the coded data")
        b = self.coded[self.pos]
        self.pos += 1
        return b

    def normalise(self) -> None:
        """Section 7, ``normalise()``."""
        while self.range < (1 << 24):
            self.range = (self.range << 8) % (1 << 32)
            self.code = ((self.code << 8) | self.byte()) % (1 << 32)

    def bit(self, probs, i: int) -> int:
        """Section 7, ``decode_bit(p)`` with ``p = probs[i]``, updated in place; for a
        table of two-rate variables section 16.2's ``decode_bit2``."""
        if isinstance(probs, TwoRateProbs):
            return self.bit2(probs, i)
        p = probs.p[i]
        bound = (self.range >> 12) * p
        if self.code < bound:
            self.range = bound
            probs.p[i] = p + ((4096 - p) >> 5)
            b = 0
        else:
            self.code = self.code - bound
            self.range = self.range - bound
            probs.p[i] = p - (p >> 5)
            b = 1
        self.normalise()
        return b

    def bit2(self, v: TwoRateProbs, i: int) -> int:
        """Section 16.2, ``decode_bit2(v)`` with ``v = P[i]``, updated in place."""
        p = (v.a[i] + v.b[i]) >> 5
        bound = (self.range >> 12) * p
        if self.code < bound:
            self.range = bound
            bit = 0
        else:
            self.code = self.code - bound
            self.range = self.range - bound
            bit = 1
        fast = min(v.n[i] + 1, 4)
        slow = min(v.n[i] + 1, 7)
        if bit == 0:
            v.a[i] = v.a[i] + ((65536 - v.a[i]) >> fast)
            v.b[i] = v.b[i] + ((65536 - v.b[i]) >> slow)
        else:
            v.a[i] = v.a[i] - (v.a[i] >> fast)
            v.b[i] = v.b[i] - (v.b[i] >> slow)
        v.n[i] = min(v.n[i] + 1, 6)
        self.normalise()
        return bit

    def direct(self, n: int) -> int:
        """Section 7, ``decode_direct(n)``; ``direct(0) = 0``."""
        v = 0
        for _ in range(n):
            self.range = self.range >> 1
            if self.code >= self.range:
                self.code = self.code - self.range
                b = 1
            else:
                b = 0
            v = (v << 1) | b
            self.normalise()
        return v
