"""Fixtures for the firmware tests: the vectors generator module, the built ELF and gaitsim."""

from __future__ import annotations

import importlib.util
import os
import select
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
ELF = FIRMWARE / "build" / "avr" / "gaitbot-mega2560.elf"
GAITSIM = FIRMWARE / "build" / "host" / "gaitsim"


def _module(path: Path):
    """A script of the firmware folder, imported by path."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def vectors_module():
    """firmware/vectors/gen_vectors.py, imported by path."""
    return _module(FIRMWARE / "vectors" / "gen_vectors.py")


@pytest.fixture(scope="session")
def protocol_module():
    """firmware/gen_protocol.py, imported by path."""
    return _module(FIRMWARE / "gen_protocol.py")


@pytest.fixture(scope="session")
def firmware_build():
    """Build the AVR ELF and gaitsim (make -C firmware host-build); skip without the toolchain."""
    missing = [t for t in ("avr-gcc", "cmake", "make", "pkg-config") if not shutil.which(t)]
    if not missing and subprocess.run(["pkg-config", "--exists", "simavr"]).returncode != 0:
        missing.append("libsimavr-dev")
    if missing:
        pytest.skip(f"firmware toolchain missing ({', '.join(missing)}): apt-get install gcc-avr avr-libc "
                    "simavr libsimavr-dev libelf-dev cmake pkg-config")
    r = subprocess.run(["make", "-C", str(FIRMWARE), "host-build"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert ELF.exists() and GAITSIM.exists()
    return ELF, GAITSIM


class SimBoard:
    """A gaitsim process: the firmware in simavr with its host UART on a pty."""

    def __init__(self, gaitsim: Path, elf: Path, eeprom: Path, *extra: str) -> None:
        self.proc = subprocess.Popen([str(gaitsim), str(elf), "--eeprom", str(eeprom), *extra],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
        self.port = self._read_port()

    def _read_port(self) -> str:
        """The pty path from gaitsim's "uart0 /dev/pts/N" line (unbuffered reads: select stays true)."""
        fd = self.proc.stdout.fileno()
        buf = b""
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], 0.2)
            if ready:
                chunk = os.read(fd, 256)
                if not chunk:
                    break
                buf += chunk
                for line in buf.decode(errors="replace").splitlines():
                    if line.startswith("uart0 ") and buf.endswith(b"\n"):
                        return line.split()[1]
        self.stop()
        raise AssertionError(f"gaitsim did not start: {self.proc.stderr.read().decode(errors='replace')}")

    def wait(self, timeout_s: float) -> int:
        """Wait for a run with --ms to end by itself."""
        return self.proc.wait(timeout=timeout_s)

    def stop(self) -> int:
        """SIGTERM: gaitsim writes the EEPROM image back and exits (a power-off)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(self.proc.pid, signal.SIGKILL)
            return self.proc.wait()


@pytest.fixture
def sim_board(firmware_build):
    """Factory: sim_board(eeprom_path, *gaitsim_args) -> SimBoard; every board stopped at the end."""
    elf, gaitsim = firmware_build
    boards: list[SimBoard] = []

    def make(eeprom: Path, *extra: str) -> SimBoard:
        b = SimBoard(gaitsim, elf, eeprom, *extra)
        boards.append(b)
        return b

    yield make
    for b in boards:
        b.stop()
