"""The register map page (docs/register-map.md): the HMI ⇄ PLC contract with Modbus addresses.

Generated from `protocols.contract` (the devices) and `protocols.modbus_map` (their addresses),
so the page cannot drift from the code: `python -m protocols.contract_doc` prints the table,
and a test checks that docs/register-map.md holds exactly that.
"""

from __future__ import annotations

from protocols import contract
from protocols.modbus_map import bit_address, register_address

DOC_BEGIN = "<!-- BEGIN GENERATED: python -m protocols.contract_doc -->"
DOC_END = "<!-- END GENERATED -->"


def _address(entry: contract.Entry) -> str:
    ref = entry.ref
    if ref.kind == "M":
        return f"coil 0x{bit_address(ref):04X} ({bit_address(ref)})"
    lo = register_address(ref)
    if entry.words == 2:
        return f"holding 0x{lo:04X}-0x{lo + 1:04X} ({lo}-{lo + 1})"
    return f"holding 0x{lo:04X} ({lo})"


def _device(entry: contract.Entry) -> str:
    if entry.words == 2:
        ref = entry.ref
        return f"{ref.kind}{ref.index + 1},{ref.kind}{ref.index}"
    return entry.device


def render() -> str:
    lines = [DOC_BEGIN, ""]
    groups = (
        ("Commands (the HMI sets the bit; the PLC clears it when it takes the command)",
         contract.COMMANDS),
        ("Status", contract.STATUS),
        ("Controller lease (one controller commands at a time)", contract.LEASE),
        ("Targets, pulse coordinates (32-bit, low word first)", contract.TARGETS),
        ("Frequencies (32-bit, low word first; eqs. 17-18)", contract.FREQUENCIES),
        ("Current values, copied every scan (32-bit, low word first)", contract.POSITIONS),
    )  # fmt: skip
    for title, entries in groups:
        lines += [f"### {title}", ""]
        lines += ["| name | device | Modbus address | direction | meaning | units |"]
        lines += ["|---|---|---|---|---|---|"]
        for e in entries:
            lines.append(
                f"| `{e.name}` | {_device(e)} | {_address(e)} | {e.direction.value} | "
                f"{e.meaning} | {e.units or '-'} |"
            )
        lines.append("")
    lines += _lease() + _own() + _thirty_two_bit() + _ranges() + _alarms()
    lines += [DOC_END]
    return "\n".join(lines)


# The commands a client copies, with the emulator's default address; the tests run them (with
# the test emulator's port) and check what they print.
HOST, PORT = "127.0.0.1", 5020
EXAMPLE = -20000  # the w target the pymodbus example writes


def mbpoll_read_positions(host: str = HOST, port: int = PORT) -> list[str]:
    """mbpoll reading D110-D117 (x, y, z, w current values) as four signed 32-bit values."""
    first = register_address(contract.POSITIONS[0].ref)
    return ["mbpoll", "-m", "tcp", "-p", str(port), "-0", "-1", "-t", "4:int",
            "-r", str(first), "-c", str(len(contract.POSITIONS)), host]  # fmt: skip


def pymodbus_snippet(host: str = HOST, port: int = PORT) -> str:
    """pymodbus (3.x) reading the current values and writing a target, low word first."""
    pos = register_address(contract.POSITIONS[0].ref)
    n = 2 * len(contract.POSITIONS)
    tw = register_address(contract.BY_NAME["target_w"].ref)
    return "\n".join(
        [
            "from pymodbus.client import ModbusTcpClient",
            "",
            f'c = ModbusTcpClient("{host}", port={port})',
            "c.connect()",
            "I32 = c.DATATYPE.INT32",
            f"regs = c.read_holding_registers({pos}, count={n}).registers  # D110-D117",
            "x, y, z, w = (",
            '    c.convert_from_registers(regs[i : i + 2], I32, word_order="little")'
            f" for i in range(0, {n}, 2)",
            ")",
            f'c.write_registers({tw}, c.convert_to_registers({EXAMPLE}, I32, word_order="little"))',
            "c.close()",
        ]
    )


def _lease() -> list[str]:
    c = contract
    return [
        "### How the lease works",
        "",
        f"- take: write `lease_request_id` = your id and `lease_request_op` = {c.LEASE_TAKE} in"
        " one request (FC10); the PLC grants it in its next scan if the lease is free or"
        " already yours, and clears both registers; read `lease_owner` to see who has it.",
        f"- heartbeat: the same request, at least every {c.LEASE_HEARTBEAT_S:g} s (the HMI's"
        f" rate); a lease without one for {c.LEASE_TIMEOUT_S:g} s is free again (`lease_age`"
        " counts up to it). Expiry frees the lease and stops nothing.",
        f"- take over: op {c.LEASE_TAKE_OVER} (`palletizer hmi ... --take-over`); release: op"
        f" {c.LEASE_RELEASE}, by the owner.",
        "- commands: while a lease is held, write `command_from` = your id, then the command"
        " bit. A command bit set by anyone else is cleared and refused with bit 15 (nothing"
        f" stops); {' and '.join(f'`{n}`' for n in c.UNLEASED_COMMANDS)} are always taken."
        " With no lease held every command is taken, as before (a raw Modbus client needs none).",
        "- the id and the command bit are two requests: a client that sets a command bit"
        " without writing `command_from` in the one scan between them is taken as the owner."
        " The lease keeps cooperating controllers apart; it is not access control (that is"
        " `palletizer emulator --allow-from`, `--writable`, docs/modbus.md).",
        "",
    ]


def _own() -> list[str]:
    spans = ", ".join(f"{k}{a}-{k}{b}" for k, a, b in contract.PROGRAM_OWN)
    return [
        "### The program's own devices: writing them is a fault",
        "",
        f"The program keeps its state in {spans} (and in the devices its comments name:"
        " homing phases M300-M313, arrivals M320-M324, the 1PG command bits M60-M75). They are"
        " not part of the contract: a client that writes them causes a fault, like editing a"
        " running PLC's memory. The status devices above are copies the program writes every"
        " scan: writing them changes nothing (st_homed forced ON is OFF again in the next"
        " scan). The program re-writes its homing constants (D0, D10, the D8342-D8369 speeds"
        " and times) when it takes `cmd_home`, re-reads the current values before the move"
        " checks use them, starts a move on the targets and frequencies its checks saw (a"
        " write between the two scans is undone), and sets bit 14 when a current value"
        " changes while its output is"
        f" idle. Watchdogs: homing or a move without progress for {contract.WATCHDOG_S:g} s"
        " sets bit 12 or 13 and stops motion. After any sequence of writes, `cmd_reset` then"
        " `cmd_home` brings the cell back (tests/emulator/cell/test_guard_fuzz.py).",
        "",
    ]


def _thirty_two_bit() -> list[str]:
    return [
        "### 32-bit values",
        "",
        "Targets, frequencies and current values are signed 32-bit integers, two's complement,"
        " low word first: D*n* holds the low 16 bits, D*n*+1 the high 16 bits (the FX3U's own"
        f" order). {EXAMPLE} is D106 = 0x{EXAMPLE & 0xFFFF:04X},"
        f" D107 = 0x{(EXAMPLE >> 16) & 0xFFFF:04X}.",
        "",
        "mbpoll (`-t 4:int` reads 32-bit integers; its default word order is low word first,"
        " which is this one; do not pass `-B`, big-endian word order):",
        "",
        "```sh",
        " ".join(mbpoll_read_positions()),
        "```",
        "",
        'pymodbus: `convert_from_registers` / `convert_to_registers` with `word_order="little"`'
        " (their default, big, reads the words swapped):",
        "",
        "```python",
        pymodbus_snippet(),
        "```",
        "",
    ]


def _ranges() -> list[str]:
    lim = f"{contract.TARGET_LIMIT_PLS:,}"
    f_min, f_max = f"{contract.FREQ_MIN_HZ:,}", f"{contract.FREQ_MAX_HZ:,}"
    return [
        "### What a move accepts",
        "",
        "Checked when the PLC takes `cmd_move`, for all four axes before any of them starts;"
        " a refused move moves nothing, clears `cmd_move` and `st_move_done` and sets its bit.",
        "",
        "| value | accepted | outside |",
        "|---|---|---|",
        f"| target (D100-D107) | -{lim} .. {lim} pls | bit 11, nothing moves |",
        f"| frequency (D200-D207) | 0 (the axis stays) or {f_min} .. {f_max} Hz"
        " | bit 11, nothing moves |",
        "| frequency 0 | only for an axis already at its target (current value = target)"
        " | bit 10, nothing moves |",
        "",
    ]


def _alarms() -> list[str]:
    recovery = {bit: r for r in contract.RECOVERY for bit in r.bits}
    lines = [
        "### Alarm bits (D30)",
        "",
        "`st_alarm` is ON while any bit is set. The faults stop motion (the axes decelerate,"
        " homing ends, no move is taken until they are cleared); the refusals are information:"
        " the command was not taken and whatever was running goes on.",
        "",
        "| bit | meaning | kind | cleared by | homing needed after |",
        "|---|---|---|---|---|",
    ]
    for bit, text in contract.ALARM_BITS.items():
        kind = "fault: stops motion" if bit in contract.STOPS_MOTION else "refusal: stops nothing"
        r = recovery[bit]
        lines.append(
            f"| {bit} | {text} | {kind} | {r.cleared_by} | {'yes' if r.needs_homing else 'no'} |"
        )
    lines += [
        "",
        f"Mask of the faults: D30 & 0x{contract.STOPS_MOTION_MASK:04X}"
        f" ({contract.STOPS_MOTION_MASK}).",
        "",
    ]
    return lines


if __name__ == "__main__":
    print(render())
