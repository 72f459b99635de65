"""Request handling on DeviceMemory: the FX3U-specific encodings and choices of docs/modbus.md.

Expected PDUs are written by hand from the spec and docs/hardware.md#fx3u-devices; memory is set
and checked through DeviceMemory's own accessors, not through the code under test.
"""

from __future__ import annotations

from array import array

from hypothesis import given
from hypothesis import strategies as st

from emulator.plc.devices import DeviceMemory
from protocols.modbus_pdu import handle_pdu


def h(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


def run(memory: DeviceMemory, request: str, *, running: bool = True) -> str:
    return handle_pdu(h(request), memory, running=running).hex(" ").upper()


def test_packed_m_register_reads_and_writes_bits() -> None:
    mem = DeviceMemory()
    mem.set_bit("M", 16, True)
    mem.set_bit("M", 31, True)
    assert run(mem, "03 2479 0001") == "03 02 80 01"  # M16 = bit 0, M31 = bit 15
    assert run(mem, "06 2479 0006") == "06 24 79 00 06"
    assert [mem.get_bit("M", i) for i in range(16, 32)] == [False, True, True] + [False] * 13


def test_packed_y_register_uses_octal_numbers() -> None:
    mem = DeviceMemory()
    mem.set_bit("Y", 0o10, True)  # Y010 is the 9th output: bit 8 of Y000-Y017
    mem.set_bit("Y", 0o20, True)  # Y020: bit 0 of the second register
    assert run(mem, "03 27A8 0002") == "03 04 01 00 00 01"
    assert run(mem, "01 3308 0001") == "01 01 01"


def test_x_only_as_discrete_inputs_and_read_only_registers() -> None:
    mem = DeviceMemory()
    mem.set_bit("X", 0o17, True)
    assert run(mem, "02 340F 0001") == "02 01 01"
    assert run(mem, "04 27B8 0001") == "04 02 80 00"
    assert run(mem, "05 3400 FF00") == "85 02"  # X is not in the coil map
    assert run(mem, "06 27B8 0000") == "86 02"
    assert run(mem, "16 27B8 0000 0000") == "96 02"
    assert mem.get_bit("X", 0o17) is True


def test_thirty_two_bit_counter_is_two_registers_low_word_first() -> None:
    mem = DeviceMemory()
    mem.set_s32("CN", 200, -2)  # 0xFFFFFFFE
    assert run(mem, "03 2408 0002") == "03 04 FF FE FF FF"
    mem.set_s32("CN", 201, 5)
    assert run(mem, "06 240B 0001") == "06 24 0B 00 01"  # high word of CN201
    assert mem.get_s32("CN", 201) == 0x0001_0005
    assert run(mem, "06 240A FFFF") == "06 24 0A FF FF"  # low word keeps the high word
    assert mem.get_s32("CN", 201) == 0x0001_FFFF


def test_current_value_register_pair() -> None:
    mem = DeviceMemory()
    assert run(mem, "10 2094 0002 04 5678 1234") == "10 20 94 00 02"  # D8340, D8341
    assert mem.get_s32("D", 8340) == 0x1234_5678


def test_read_across_contiguous_areas() -> None:
    mem = DeviceMemory()
    mem.set_word("D", 7999, 0x0102)
    mem.set_word("D", 8000, 0x0304)
    assert run(mem, "03 1F3F 0002") == "03 04 01 02 03 04"
    assert run(mem, "03 27C7 0002") == "83 02"  # X registers end at 0x27C7, then a gap


def test_report_slave_id_follows_the_run_flag() -> None:
    mem = DeviceMemory()
    assert run(mem, "11", running=True) == "11 02 F3 FF"
    assert run(mem, "11", running=False) == "11 02 F3 00"
    assert run(mem, "11 00") == "91 03"


def test_diagnostics_other_sub_functions() -> None:
    mem = DeviceMemory()
    assert run(mem, "08 0005 0000") == "88 01"  # not in the FX3U-485ADP-MB's list
    assert run(mem, "08 0014 0000") == "88 01"
    assert run(mem, "08 00") == "88 03"


def test_functions_outside_the_fx3u_list() -> None:
    mem = DeviceMemory()
    for fc in (0x14, 0x15, 0x18, 0x2B, 0x80, 0x83):
        assert run(mem, f"{fc:02X} 0000 0001") == f"{(fc & 0x7F) | 0x80:02X} 01"
    for fc in (0x07, 0x0B, 0x0C):  # served: a request with data has the wrong length (03)
        assert run(mem, f"{fc:02X} 0000 0001") == f"{fc | 0x80:02X} 03"


def test_refused_requests_write_nothing() -> None:
    mem = DeviceMemory()
    before = mem.snapshot()
    assert run(mem, "10 27B6 0003 06 FFFF FFFF FFFF") == "90 02"  # last register is X
    assert run(mem, "0F 33FE 0003 01 07") == "8F 02"  # Y376, Y377, then no coil
    assert run(mem, "17 B000 0001 0000 0001 02 1234") == "97 02"  # bad read, good write
    assert run(mem, "10 0000 0002 03 1234 56") == "90 03"
    assert mem.snapshot() == before


def test_unexpected_failure_is_exception_04() -> None:
    class Broken(DeviceMemory):
        __slots__ = ()

        def word_table(self, kind: str) -> array[int]:
            raise RuntimeError("table lost")

    assert run(Broken(), "03 0000 0001") == "83 04"


_writable = st.sampled_from([(0x0000, 0x1F3F), (0x1F40, 0x27B7), (0x3000, 0xAFFF)])


@given(data=st.data(), span=_writable)
def test_write_then_read_round_trips(data: st.DataObject, span: tuple[int, int]) -> None:
    low, high = span
    start = data.draw(st.integers(low, high))
    quantity = data.draw(st.integers(1, min(123, high - start + 1)))
    values = data.draw(st.lists(st.integers(0, 0xFFFF), min_size=quantity, max_size=quantity))
    mem = DeviceMemory()
    payload = b"".join(v.to_bytes(2, "big") for v in values)
    request = bytes([0x10]) + start.to_bytes(2, "big") + quantity.to_bytes(2, "big")
    assert handle_pdu(request + bytes([2 * quantity]) + payload, mem, running=True)[0] == 0x10
    read = bytes([0x03]) + start.to_bytes(2, "big") + quantity.to_bytes(2, "big")
    assert handle_pdu(read, mem, running=True) == bytes([0x03, 2 * quantity]) + payload


@given(
    current=st.integers(0, 0xFFFF), and_mask=st.integers(0, 0xFFFF), or_mask=st.integers(0, 0xFFFF)
)
def test_mask_write_bit_by_bit(current: int, and_mask: int, or_mask: int) -> None:
    # Spec 6.16 in words: where the AND mask has a 1 the bit is kept, elsewhere the OR mask's bit.
    mem = DeviceMemory()
    mem.set_word("D", 10, current)
    request = h("16 000A") + and_mask.to_bytes(2, "big") + or_mask.to_bytes(2, "big")
    assert handle_pdu(request, mem, running=True) == request
    result = mem.get_word("D", 10)
    for bit in range(16):
        expected = (current if and_mask >> bit & 1 else or_mask) >> bit & 1
        assert result >> bit & 1 == expected


@given(bits=st.lists(st.booleans(), min_size=1, max_size=2000), start=st.integers(0, 5000))
def test_read_coils_packs_lsb_first(bits: list[bool], start: int) -> None:
    mem = DeviceMemory()
    for i, bit in enumerate(bits):
        mem.set_bit("M", start + i, bit)
    request = bytes([0x01]) + start.to_bytes(2, "big") + len(bits).to_bytes(2, "big")
    response = handle_pdu(request, mem, running=True)
    assert response[1] == (len(bits) + 7) // 8
    for i, bit in enumerate(bits):
        assert (response[2 + i // 8] >> (i % 8)) & 1 == int(bit)
    assert response[-1] >> (len(bits) % 8 or 8) == 0  # padding bits are zero
