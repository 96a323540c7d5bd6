"""The AVR image: builds with zero warnings, reports flash/RAM, platformio.ini agrees, flash CLI."""
from __future__ import annotations

import configparser
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "firmware" / "avr"))
import pio_env  # noqa: E402

needs_avr = pytest.mark.skipif(shutil.which("avr-g++") is None, reason="needs avr-g++ (gcc-avr)")


@needs_avr
def test_avr_image_builds_without_warnings_and_reports_size(tmp_path):
    out = REPO / "build" / "avr"
    for p in out.glob("obj/**/*.o"):
        p.unlink()
    r = subprocess.run(["make", "-f", str(REPO / "firmware/avr/Makefile")], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "warning" not in (r.stdout + r.stderr).lower()
    assert "-Wall -Wextra -Werror" in r.stdout and "-Os" in r.stdout and "-std=gnu++14" in r.stdout
    assert "-fno-exceptions -fno-rtti" in r.stdout and "-mmcu=atmega2560" in r.stdout
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("wristctl.elf: flash")]
    assert line, r.stdout
    from wristctl.pil import avr_size
    size = avr_size(out / "wristctl.elf")
    assert f"flash {size['flash_bytes']} bytes" in line[0]
    assert f"RAM static {size['ram_static_bytes']} bytes" in line[0]
    assert (out / "wristctl.hex").read_text().startswith(":")
    # RAM: issue 5's budget is 4 KiB with the deepest stack (measured by bench avr, ~500 bytes);
    # flash: the Mega's 256 KiB less the 8 KiB bootloader (the tables' own limit is below)
    assert size["ram_static_bytes"] < 4096 - 512 and size["flash_bytes"] < 253952


@needs_avr
def test_the_rx_ring_leaves_no_padding_in_ram():
    """The UART's 256-byte aligned RX ring starts .bss (firmware/avr/Makefile links uart.o first):
    after the other variables its alignment would leave up to 255 bytes of RAM unused."""
    elf = REPO / "build/avr/wristctl.elf"
    r = subprocess.run(["avr-nm", "-n", "-S", "-C", str(elf)], capture_output=True, text=True)
    if r.returncode:
        pytest.skip("image not built")
    syms = [ln.split(maxsplit=3) for ln in r.stdout.splitlines()]
    start = next(int(a, 16) for a, *rest in syms if rest and rest[-1] == "__bss_start")
    ring = next(int(f[0], 16) for f in syms if len(f) == 4 and f[3].endswith("rx_buf"))
    assert ring == (start + 255) // 256 * 256, (hex(start), hex(ring))


@needs_avr
def test_tables_are_in_flash():
    """The step pattern's sine table and the controller's generated tables live in flash, not in RAM."""
    r = subprocess.run(["avr-nm", "-C", str(REPO / "build/avr/wristctl.elf")], capture_output=True, text=True)
    if r.returncode:
        pytest.skip("image not built")
    syms = {ln.split()[-1]: ln.split()[0] for ln in r.stdout.splitlines() if len(ln.split()) >= 3}
    for name in ("kSine", "kTanhTable", "kDlTable", "kTmbTable", "kCrcTables"):
        found = [a for s, a in syms.items() if s.endswith(name)]
        assert found, name
        # program memory (below 0x800000), and within the first 64 KiB: pgm_read_* takes 16-bit addresses
        assert int(found[0], 16) < 0x10000 - 0x400, name


def test_platformio_ini_names_only_existing_files_and_the_makefile_flags():
    cp = configparser.ConfigParser(inline_comment_prefixes=(";",))
    cp.read(REPO / "platformio.ini")
    env = cp["env:megaatmega2560"]
    assert env["platform"] == "atmelavr" and env["board"] == "megaatmega2560"
    assert "framework" not in env
    assert cp["platformio"]["src_dir"] == "firmware"
    srcs = pio_env.sources(cp)
    assert srcs and all((REPO / s).is_file() for s in srcs)
    assert "firmware/core/stepper.cpp" in srcs and "firmware/avr/main.cpp" in srcs
    for pattern in pio_env.re.findall(r"[+-]<([^>]*)>", env["build_src_filter"]):
        if pattern != "*":
            assert list((REPO / "firmware").glob(pattern)), pattern
    flags = pio_env.flags(cp)
    for f in ("-Os", "-std=gnu++14", "-fno-exceptions", "-fno-rtti", "-Wall", "-Wextra", "-Werror"):
        assert f in flags
    for inc in (f[2:] for f in flags if f.startswith("-I")):
        assert (REPO / inc).is_dir(), inc


@pytest.mark.skipif(shutil.which("pio") is None, reason="PlatformIO not installed")
def test_pio_project_config_parses():
    r = subprocess.run(["pio", "project", "config", "--json-output"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "megaatmega2560" in r.stdout


def test_flash_dry_run_prints_the_avrdude_command():
    from wristctl.flash import flash
    r = CliRunner().invoke(flash, ["--port", "/dev/ttyACM7", "--dry-run"])
    assert r.exit_code == 0, r.output
    cmd = r.output.split()
    assert cmd[0] == "avrdude"
    assert " ".join(cmd[1:]).startswith("-p atmega2560 -c wiring -P /dev/ttyACM7 -b 115200 -D -U flash:w:")
    assert cmd[-1].endswith("build/avr/wristctl.hex:i")
    r = CliRunner().invoke(flash, ["--pio", "--dry-run", "--port", "/dev/ttyUSB0"])
    assert r.exit_code == 0 and r.output.startswith("pio run -e megaatmega2560 -t upload")


def test_pin_map_is_one_header_with_arduino_numbers():
    src = (REPO / "firmware/avr/pins.h").read_text()
    for pin in ("D11", "D5", "D6", "D46", "D22", "D23", "D28", "D29"):
        assert pin in src
    others = [p for p in (REPO / "firmware/avr").glob("*.cpp") if "PORTA" in p.read_text()]
    assert not [p.name for p in others if p.name != "steps.cpp"]


def test_flash_checks_its_image_and_port_before_avrdude(tmp_path):
    from wristctl.flash import flash

    r = CliRunner().invoke(flash, ["--hex", str(tmp_path / "none.hex"), "--dry-run"])
    assert r.exit_code == 1 and "No such file" in r.output, r.output
    (tmp_path / "notes.txt").write_text("not an image\n")
    r = CliRunner().invoke(flash, ["--hex", str(tmp_path / "notes.txt"), "--dry-run"])
    assert r.exit_code == 1 and "is not an Intel HEX image" in r.output, r.output
    (tmp_path / "w.hex").write_text(":00000001FF\n")
    r = CliRunner().invoke(flash, ["--hex", str(tmp_path / "w.hex"), "--port", str(tmp_path / "ttyUSB9")])
    assert r.exit_code == 1 and "does not exist: is the Mega plugged in?" in r.output, r.output


def test_flash_says_a_missing_avrdude_before_building(tmp_path, monkeypatch):
    from wristctl import flash as flash_mod

    def no_build():
        raise AssertionError("built before the port and avrdude were checked")

    monkeypatch.setattr(flash_mod, "build_avr", no_build)
    monkeypatch.setenv("PATH", str(tmp_path))  # (no avrdude on it)
    (tmp_path / "ttyACM0").write_text("")
    r = CliRunner().invoke(flash_mod.flash, ["--port", str(tmp_path / "ttyACM0")])
    assert r.exit_code == 1 and "avrdude not found (Debian: apt-get install avrdude)" in r.output, r.output


def test_flash_says_what_to_do_when_avrdude_fails(tmp_path, monkeypatch):
    from wristctl.flash import flash

    fake = tmp_path / "avrdude"  # (as avrdude on a port with no bootloader behind it)
    fake.write_text("#!/bin/sh\necho 'avrdude error: timeout communicating with programmer' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:/usr/bin:/bin")
    (tmp_path / "w.hex").write_text(":00000001FF\n")
    (tmp_path / "ttyUSB9").write_text("")
    r = CliRunner().invoke(flash, ["--hex", str(tmp_path / "w.hex"), "--port", str(tmp_path / "ttyUSB9")])
    assert r.exit_code == 1, r.output
    assert f"avrdude failed (exit 1) on {tmp_path / 'ttyUSB9'}" in r.output and "wristctl ports" in r.output
    (tmp_path / "pio").write_text("#!/bin/sh\nexit 3\n")
    (tmp_path / "pio").chmod(0o755)
    r = CliRunner().invoke(flash, ["--pio", "--port", str(tmp_path / "ttyUSB9")])
    assert r.exit_code == 1 and f"pio run -t upload failed (exit 3) on {tmp_path / 'ttyUSB9'}" in r.output, r.output
