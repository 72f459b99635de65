"""Opt-in access control for the Modbus face: which peers may connect, and what they may write.

The default is the real FX3U's: any client may write any device (what a HIL test needs to
reproduce). A site that exposes the emulator on a network narrows it:

- `allow_from`: peers outside these networks are closed at accept (no Modbus reply at all);
- `read_only`: every write function (05 06 0F 10 16 17) answers exception **01**, illegal
  function, because in this mode the function itself is not an allowed action, whatever the
  address (spec v1.1b3 section 7: 01 = "not an allowable action for the server");
- writable `contract`: writes only to the register contract's HMI → PLC devices; any other
  address answers exception **02**, illegal data address, the same answer the map already
  gives for a read-only area (the X registers), since the function is allowed and the address
  is what is refused. The spec's check order holds: a bad quantity or value is still 03.
"""

from __future__ import annotations

import enum
import ipaddress
from collections.abc import Mapping
from dataclasses import dataclass, field

from protocols import contract
from protocols.modbus_map import Table, bit_address, register_address

IPNetwork = ipaddress.IPv4Network | ipaddress.IPv6Network

WRITE_FUNCTIONS = frozenset((0x05, 0x06, 0x0F, 0x10, 0x16, 0x17))
ILLEGAL_FUNCTION = 0x01
ILLEGAL_DATA_ADDRESS = 0x02


class WriteScope(enum.Enum):
    """--writable: every writable area (the FX3U's behaviour) or the contract's devices only."""

    ALL = "all"
    CONTRACT = "contract"


def contract_addresses() -> dict[Table, frozenset[int]]:
    """Modbus addresses of the register contract entries the HMI writes (HMI → PLC, both ways).

    Commands (M10-M16) as coils; targets D100-D107, frequencies D200-D207 and the box count
    D500 (the HMI zeroes it when a job starts) as holding registers. The packed M registers
    are not included: writing one writes 16 M devices, most of them not in the contract.
    """
    coils: set[int] = set()
    registers: set[int] = set()
    for entry in contract.ENTRIES:
        if entry.direction not in (contract.Direction.HMI_TO_PLC, contract.Direction.BOTH):
            continue
        if entry.device.startswith("M"):
            coils.add(bit_address(entry.device))
        else:
            first = register_address(entry.device)
            registers.update(range(first, first + entry.words))
    return {Table.COILS: frozenset(coils), Table.HOLDING_REGISTERS: frozenset(registers)}


@dataclass(frozen=True, slots=True)
class AccessPolicy:
    """Who may connect and what they may write; `AccessPolicy()` is the FX3U's open default."""

    allow_from: tuple[IPNetwork, ...] = ()  # empty: any peer
    read_only: bool = False
    writable: WriteScope = WriteScope.ALL
    _addresses: Mapping[Table, frozenset[int]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.writable is WriteScope.CONTRACT and not self._addresses:
            object.__setattr__(self, "_addresses", contract_addresses())

    @property
    def is_open(self) -> bool:
        """True for the default: any peer, any write."""
        return not self.allow_from and not self.read_only and self.writable is WriteScope.ALL

    def admits(self, host: str) -> bool:
        """True if a peer at `host` may connect."""
        if not self.allow_from:
            return True
        try:
            address = ipaddress.ip_address(host.split("%", 1)[0])
        except ValueError:
            return False
        if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
            address = address.ipv4_mapped
        return any(address in net for net in self.allow_from)

    def refuses_function(self, function: int) -> int | None:
        """The exception code for a write function in read-only mode, else None."""
        if self.read_only and function in WRITE_FUNCTIONS:
            return ILLEGAL_FUNCTION
        return None

    def refuses_write(self, table: Table, start: int, count: int) -> int | None:
        """The exception code if any address of a write is outside the writable scope."""
        if self.writable is WriteScope.ALL:
            return None
        allowed = self._addresses.get(table, frozenset())
        if all(a in allowed for a in range(start, start + count)):
            return None
        return ILLEGAL_DATA_ADDRESS


OPEN = AccessPolicy()


def parse_networks(text: str) -> tuple[IPNetwork, ...]:
    """ "10.0.0.0/8,192.168.1.7" → networks; ValueError naming the bad part."""
    nets: list[IPNetwork] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise ValueError(f"empty network in {text!r}")
        try:
            nets.append(ipaddress.ip_network(part, strict=False))
        except ValueError:
            raise ValueError(f"{part!r} is not an IP address or CIDR network") from None
    return tuple(nets)
