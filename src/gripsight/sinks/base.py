"""What every sink shares: it is closed once, and works as a context manager."""

from __future__ import annotations

from types import TracebackType
from typing import Self

__all__ = ["Sink"]


class Sink:
    """Base of the sinks: ``with Sink(...) as s:`` closes ``s`` on the way out."""

    def close(self) -> None:
        """Finish writing; subclasses flush and close their files here."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
