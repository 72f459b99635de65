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
    lines += ["### Alarm bits (D30)", "", "| bit | meaning |", "|---|---|"]
    lines += [f"| {bit} | {text} |" for bit, text in contract.ALARM_BITS.items()]
    lines += ["", DOC_END]
    return "\n".join(lines)


if __name__ == "__main__":
    print(render())
