"""What :class:`~parc.sources.bag.BagSource` needs from a bag: its topics, and messages of some topics in time order."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

__all__ = ["Reader", "Topic"]


@dataclass
class Topic:
    name: str
    msgtype: str
    count: int


class Reader:
    """A bag opened for reading. ``notes`` lists what could not be read (in words)."""

    topics: dict[str, Topic]
    notes: list[str]

    def first(self, topic: str) -> Any | None:
        for _, _, msg in self.messages({topic}):
            return msg
        return None

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        """``(topic, log time in ns, decoded message)`` of the given topics, in time order."""
        raise NotImplementedError

    def close(self) -> None:
        pass
