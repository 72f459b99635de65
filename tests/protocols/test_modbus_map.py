"""The address map as data: lookups checked by hand against the manual's tables, and its shape."""

from __future__ import annotations

import itertools

import pytest

from cellspec.errors import DeviceError
from protocols.modbus_map import (
    COILS,
    DISCRETE_INPUTS,
    HOLDING_REGISTERS,
    Area,
    Encoding,
    Table,
    bit_address,
    find_area,
    packed_register_address,
    register_address,
)


@pytest.mark.parametrize(
    ("device", "table", "address"),
    [
        ("M0", Table.COILS, 0x0000),
        ("M7679", Table.COILS, 0x1DFF),
        ("M8000", Table.COILS, 0x1E00),
        ("M8511", Table.COILS, 0x1FFF),
        ("S0", Table.COILS, 0x2000),
        ("T5", Table.COILS, 0x3005),  # plain T as a bit is the contact TS5
        ("CS255", Table.COILS, 0x32FF),
        ("Y000", Table.COILS, 0x3300),
        ("Y010", Table.COILS, 0x3308),  # octal 10 = 8
        ("Y377", Table.COILS, 0x33FF),
        ("X000", Table.DISCRETE_INPUTS, 0x3400),
        ("X017", Table.DISCRETE_INPUTS, 0x340F),
        ("M100", Table.DISCRETE_INPUTS, 0x0064),
    ],
)
def test_bit_addresses(device: str, table: Table, address: int) -> None:
    assert bit_address(device, table) == address


def test_x_is_not_a_coil() -> None:
    with pytest.raises(DeviceError, match="X000"):
        bit_address("X000", Table.COILS)


@pytest.mark.parametrize(
    ("device", "address"),
    [
        ("D0", 0x0000),
        ("D100", 0x0064),
        ("D7999", 0x1F3F),
        ("D8000", 0x1F40),
        ("D8340", 0x1F40 + 340),
        ("D8511", 0x213F),
        ("TN511", 0x233F),
        ("T0", 0x2140),  # plain T as a word is the current value
        ("CN199", 0x2407),
        ("CN200", 0x2408),
        ("C255", 0x2408 + 2 * 55),
        ("R0", 0x3000),
        ("R32767", 0xAFFF),
    ],
)
def test_register_addresses(device: str, address: int) -> None:
    assert register_address(device) == address


@pytest.mark.parametrize(
    ("device", "address", "bit"),
    [
        ("M0", 0x2478, 0),
        ("M17", 0x2479, 1),
        ("M7679", 0x2657, 15),
        ("M8000", 0x2658, 0),
        ("S4095", 0x2777, 15),
        ("Y020", 0x27A9, 0),  # octal 20 = 16
        ("X017", 0x27B8, 15),
    ],
)
def test_packed_register_addresses(device: str, address: int, bit: int) -> None:
    assert packed_register_address(device) == (address, bit)


def test_bit_device_has_no_plain_register() -> None:
    with pytest.raises(DeviceError, match="M0"):
        register_address("M0")


@pytest.mark.parametrize("areas", [COILS, DISCRETE_INPUTS, HOLDING_REGISTERS])
def test_areas_are_sorted_and_disjoint(areas: tuple[Area, ...]) -> None:
    for first, second in itertools.pairwise(areas):
        assert first.stop <= second.start


def test_area_sizes_match_the_device_counts() -> None:
    # FX3U device ranges (manual), counted by hand.
    expected_devices = {
        ("D", 0): 8000, ("D", 8000): 512, ("TN", 0): 512, ("CN", 0): 200, ("CN", 200): 56,
        ("M", 0): 7680, ("M", 8000): 512, ("S", 0): 4096, ("TS", 0): 512, ("CS", 0): 256,
        ("Y", 0): 256, ("X", 0): 256, ("R", 0): 32768,
    }  # fmt: skip
    for area in HOLDING_REGISTERS:
        n = expected_devices[(area.kind, area.first_index)]
        if area.encoding is Encoding.PACKED_BITS:
            assert area.count == n // 16
        elif area.encoding is Encoding.DOUBLE_WORD:
            assert area.count == 2 * n
        else:
            assert area.count == n


def test_gaps_are_unmapped() -> None:
    for address in (0x27C8, 0x2FFF, 0xB000, 0xFFFF):
        assert find_area(Table.HOLDING_REGISTERS, address) is None
    assert find_area(Table.COILS, 0x3400) is None
    assert find_area(Table.DISCRETE_INPUTS, 0x3500) is None
