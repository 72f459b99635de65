"""A 32-BFM special unit for CPU tests: FROM/TO read and write it, and it records the writes."""

from __future__ import annotations

from dataclasses import dataclass, field

from cellspec.errors import ParameterError


@dataclass
class BfmUnit:
    bfm: dict[int, int] = field(default_factory=dict)
    writes: list[tuple[int, int]] = field(default_factory=list)

    def read_bfm(self, index: int) -> int:
        if index > 31:
            raise ParameterError(f"BFM #{index} does not exist")
        return self.bfm.get(index, 0)

    def write_bfm(self, index: int, value: int) -> None:
        if index > 31:
            raise ParameterError(f"BFM #{index} does not exist")
        self.writes.append((index, value))
        self.bfm[index] = value
