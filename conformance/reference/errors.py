"""Errors of the reference decoder (spec section 12)."""


class ReferenceDecodeError(Exception):
    """The stream cannot be decoded.  ``kind`` is one of "not-a-stream",
    "unsupported", "corrupt", "limit" (section 12; section 5.8 for "limit")."""

    def __init__(self, message: str, kind: str = "corrupt") -> None:
        super().__init__(message)
        self.kind = kind


def corrupt(message: str) -> ReferenceDecodeError:
    return ReferenceDecodeError(message, "corrupt")
