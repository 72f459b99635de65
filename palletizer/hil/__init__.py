"""Tools for hardware-in-the-loop tests of HMI and SCADA software against the virtual cell:
signal traces (VCD, CSV, PNG), timed scenarios (TOML, JUnit), a fault table and a pytest
plugin. This package reads the emulator in process, so it lives in the composition root."""

from palletizer.hil.signals import Signal, SignalError, parse_signals
from palletizer.hil.trace import Trace

__all__ = ["Signal", "SignalError", "Trace", "parse_signals"]
