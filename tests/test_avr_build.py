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


# (the venv's own pio first: `.venv/bin/python -m pytest` does not put .venv/bin on PATH)
PIO = next((str(p) for p in (Path(sys.executable).parent / "pio",) if p.exists()), shutil.which("pio"))


@pytest.mark.skipif(PIO is None, reason="PlatformIO not installed")
def test_pio_project_config_parses():
    r = subprocess.run([PIO, "project", "config", "--json-output"], cwd=REPO, capture_output=True,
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


def _pio_project(tmp_path, ini: str) -> Path:
    """A project folder laid out like this one (firmware/core, firmware/avr) with `ini` as its platformio.ini."""
    for f in ("core/a.cpp", "core/a.h", "core/laws/b.cpp", "core/laws/notes.txt", "avr/main.cpp", "avr/start.S"):
        (tmp_path / "firmware" / f).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "firmware" / f).write_text("")
    (tmp_path / "platformio.ini").write_text(ini)
    return tmp_path


# what a contributor may well write: a comment after a value, a folder, a recursive pattern
PIO_INI_AS_WRITTEN = """[platformio]
src_dir = firmware
[env:megaatmega2560]
build_src_filter =
    -<*>
    +<core/>          # the whole core
    ; the board layer:
    +<avr/**/*.cpp>
    -<core/laws/b.cpp>
build_flags =
    -Os
    -Wshadow          # one more warning
    -Ifirmware/core
"""


def test_the_makefile_reads_platformio_ini_as_platformio_does(tmp_path):
    """A `#` comment went into the compiler's command line (the shell then cut the command at it) and a
    folder pattern compiled nothing, where pio takes the comment off and the folder's every source."""
    root = _pio_project(tmp_path, PIO_INI_AS_WRITTEN)
    cp = pio_env.load(str(root))
    assert pio_env.sources(cp, str(root)) == ["firmware/avr/main.cpp", "firmware/core/a.cpp"]
    assert pio_env.flags(cp, str(root)) == ["-Os", "-Wshadow", "-Ifirmware/core"]


def test_the_makefile_links_in_pio_order():
    """pio compiles and links its sources sorted (platformio/fs.py match_src_files), whatever the filter's order."""
    srcs = pio_env.sources()
    assert srcs == sorted(srcs)
    r = subprocess.run(["make", "-s", "-f", str(REPO / "firmware/avr/Makefile"), "print-OBJS"], cwd=REPO,
                       capture_output=True, text=True)
    objs = [o.split("/build/avr/obj/", 1)[1] for o in r.stdout.split()]
    assert objs == [s[:-len(".cpp")] + ".o" for s in srcs], r.stdout + r.stderr


@pytest.mark.parametrize("ini", ["repository", "as written"])
def test_pio_env_agrees_with_platformio_itself(tmp_path, ini):
    """The very same sources and flags as PlatformIO's own reading of platformio.ini (its config parser
    and source matcher; skipped without PlatformIO in this Python)."""
    pio_config = pytest.importorskip("platformio.project.config")
    pio_fs = pytest.importorskip("platformio.fs")
    root = REPO if ini == "repository" else _pio_project(tmp_path, PIO_INI_AS_WRITTEN)
    cfg = pio_config.ProjectConfig(str(root / "platformio.ini"), parse_extra=False)
    env = "env:megaatmega2560"
    src_dir = root / "firmware"  # (pio resolves src_dir against the working directory's project)
    assert pio_env.load(str(root)).get("platformio", "src_dir") == "firmware"
    theirs = ["firmware/" + p for p in pio_fs.match_src_files(str(src_dir), cfg.get(env, "build_src_filter"),
                                                              list(pio_env.BUILD_EXTS))]
    assert pio_env.sources(root=str(root)) == theirs
    # (a `!` value is a command whose output the builder takes, run in the project's folder)
    raw = cfg.get(env, "build_flags")
    ran = [subprocess.run(v[1:], shell=True, cwd=root, capture_output=True, text=True, check=True).stdout
           if v.startswith("!") else v for v in raw]
    assert pio_env.flags(root=str(root)) == " ".join(ran).split()
    assert any(v.startswith("!") for v in raw) == (ini == "repository")  # (the build id's line)


def test_the_makefile_says_which_tools_are_missing(tmp_path):
    """Without avr-g++ on PATH: one line naming the tool and the packages (it was make's own
    "avr-g++: No such file or directory", Error 127)."""
    (tmp_path / "python3").symlink_to(sys.executable)
    env = {"PATH": str(tmp_path), "HOME": str(tmp_path)}
    r = subprocess.run([shutil.which("make"), "-f", str(REPO / "firmware/avr/Makefile")],
                       cwd=REPO, capture_output=True, text=True, env=env)
    assert r.returncode != 0
    assert "avr-g++ not found on PATH" in r.stderr and "gcc-avr" in r.stderr, r.stderr


@needs_avr
def test_the_rx_ring_starts_bss_in_any_link_order(tmp_path):
    """pio links its objects in its own order: the ring's 256-byte alignment must not pad there
    either (it had: 181 bytes more RAM than the Makefile's image, which linked uart.o first)."""
    objs = sorted((REPO / "build/avr/obj").glob("firmware/**/*.o"))
    if not objs:
        pytest.skip("image not built")
    for order in (objs, objs[::-1]):
        elf = tmp_path / "order.elf"
        subprocess.run(["avr-g++", "-mmcu=atmega2560", "-Os", "-Wl,--gc-sections", *map(str, order), "-o", str(elf)],
                       check=True)
        r = subprocess.run(["avr-nm", "-n", "-C", str(elf)], capture_output=True, text=True, check=True)
        addr = {ln.split()[-1]: int(ln.split()[0], 16) for ln in r.stdout.splitlines() if len(ln.split()) >= 3}
        start = addr["__bss_start"]
        ring = next(a for s, a in addr.items() if s.endswith("rx_buf"))
        assert ring == (start + 255) // 256 * 256, (hex(start), hex(ring))


@pytest.mark.parametrize("args, named", [(["--hex", "my.hex"], "--hex does not"),
                                         (["--baud", "57600", "--hex", "my.hex"], "--hex and --baud do not")])
def test_flash_pio_refuses_the_options_it_would_ignore(args, named):
    """pio builds and writes its own image at platformio.ini's speed: `--pio --hex my.hex` wrote that one, not my.hex."""
    from wristctl.flash import flash

    r = CliRunner().invoke(flash, ["--pio", "--dry-run", *args])
    assert r.exit_code == 2 and f"{named} apply to --pio" in r.output, r.output


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True)


@needs_avr
def test_the_hello_names_the_commit_the_image_was_built_from():
    """build_id is the first 32 bits of the git commit, build_flags bit 0 a tree whose firmware differs
    from it (protocol/messages.toml); both were always 0."""
    from wristctl import pil
    from wristctl.link.client import Client
    from wristctl.link.transport import Transport

    head = _git("rev-parse", "HEAD")
    if head.returncode != 0:
        pytest.skip("not a git checkout")
    sys.path.insert(0, str(REPO / "firmware" / "avr"))
    from build_id import SOURCES  # (the files the image is built from)

    dirty = _git("status", "--porcelain", "--", *SOURCES).stdout.strip() != ""
    elf = pil.build_avr()  # (make: with the build id of the tree as it is now)
    pil.build_pil()
    with pil.start_pil(elf, pose=False) as p:
        t = Transport(p.port)
        t.open()
        c = Client(t)
        try:
            info = c.hello(force=True)
        finally:
            c.close()
    assert info["build_id"] == int(head.stdout.strip()[:8], 16), hex(info["build_id"])
    assert bool(info["build_flags"] & 1) == dirty


def test_the_build_id_of_a_tree_without_git_is_zero(tmp_path):
    """A tarball (no .git): 0 and 0, not a failed build."""
    (tmp_path / "firmware" / "avr").mkdir(parents=True)
    shutil.copy(REPO / "firmware/avr/build_id.py", tmp_path / "firmware/avr/build_id.py")
    r = subprocess.run([sys.executable, "firmware/avr/build_id.py"], cwd=tmp_path, capture_output=True, text=True,
                       env={"PATH": "/usr/bin:/bin", "GIT_CEILING_DIRECTORIES": str(tmp_path.parent)})
    assert r.returncode == 0 and r.stdout.split() == ["-DWRIST_BUILD_ID=0x00000000UL", "-DWRIST_BUILD_FLAGS=0"], r
