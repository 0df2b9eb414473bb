"""The firmware builds, fits, passes its host-built unit tests, survives the fuzzer, and its
shared data files (codes, limits, vectors) agree with each other.

These run `make -C firmware` with a private build directory, so they do not race with other
tests that build the image into firmware/build.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "firmware"
RAM_BYTES = 2048
FLASH_BYTES = 32768 - 512  # optiboot takes the last 512 bytes
FUZZ_RUNS = 100_000

needs_avr = pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc not installed")


def make(build: Path, *targets: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["make", "-C", str(FW), f"BUILD={build}", *targets],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fwbuild")


@pytest.fixture(scope="module")
def built(build_dir: Path) -> Path:
    if shutil.which("avr-gcc") is None:
        pytest.skip("avr-gcc not installed")
    r = make(build_dir, "all")
    assert r.returncode == 0, r.stdout + r.stderr
    return build_dir


@needs_avr
def test_make_builds_an_elf_and_an_intel_hex_without_warnings(built: Path, build_dir: Path):
    elf, hexf = built / "esaco.elf", built / "esaco.hex"
    assert elf.read_bytes()[:4] == b"\x7fELF"
    lines = hexf.read_text().split()
    assert lines[0].startswith(":") and lines[-1] == ":00000001FF"
    # a clean rebuild prints no compiler warning
    r = make(build_dir / "again", "all")
    assert r.returncode == 0
    assert "warning" not in (r.stdout + r.stderr).lower(), r.stderr


@needs_avr
def test_image_fits_flash_and_uses_at_most_75_percent_of_ram(built: Path):
    out = subprocess.run(
        ["avr-size", "-A", str(built / "esaco.elf")], capture_output=True, text=True, check=True
    ).stdout
    sizes = {m[0]: int(m[1]) for m in re.findall(r"^\.(\w+)\s+(\d+)", out, re.M)}
    flash = sizes.get("text", 0) + sizes.get("data", 0)
    ram = sizes.get("data", 0) + sizes.get("bss", 0) + sizes.get("noinit", 0)
    print(
        f"flash {flash} bytes ({100 * flash / 32768:.1f}%), static RAM {ram} bytes "
        f"({100 * ram / RAM_BYTES:.1f}%)"
    )
    assert flash <= FLASH_BYTES
    assert ram <= 0.75 * RAM_BYTES


@needs_avr
def test_image_has_the_vectors_it_needs_and_no_arduino_serial(built: Path):
    syms = subprocess.run(
        ["avr-nm", str(built / "esaco.elf")], capture_output=True, text=True, check=True
    ).stdout
    for vec in ("__vector_11", "__vector_18", "__vector_19", "__vector_1"):
        # TIMER1_COMPA, USART_RX, USART_UDRE, INT0
        assert re.search(rf"\b{vec}\b", syms), vec
    assert "Serial" not in syms


def test_host_unit_tests_pass(build_dir: Path):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    r = make(build_dir, "test")
    print(r.stdout[-2000:])
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"(\d+) tests, (\d+) passed, 0 failed; (\d+) checks, 0 failed", r.stdout)
    assert m, r.stdout
    assert int(m[1]) == int(m[2]) >= 40


def test_fuzzer_runs_100k_inputs_without_a_crash_or_a_bad_frame_accepted(build_dir: Path):
    if shutil.which("clang") is None:
        pytest.skip("clang not installed (./dev.sh setup installs it)")
    r = make(build_dir, "fuzz", f"FUZZ_RUNS={FUZZ_RUNS}", "FUZZ_SEED=7", timeout=180)
    tail = (r.stdout + r.stderr)[-3000:]
    print(tail)
    assert r.returncode == 0, tail
    assert f"Done {FUZZ_RUNS} runs" in r.stderr
    m = re.search(r"fuzz_frame: (\d+) frames accepted, (\d+) damaged frames rejected", r.stderr)
    assert m and int(m[1]) + int(m[2]) >= 100_000, tail
    assert "invariant violated" not in r.stderr


def test_vectors_files_are_generated_from_the_current_rules():
    r = subprocess.run(
        [sys.executable, str(FW / "vectors" / "gen_vectors.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stdout + r.stderr


def _read_txt_vectors() -> list[dict]:
    vecs: list[dict] = []
    for line in (FW / "vectors" / "frames.txt").read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        kind, *toks = line.split(" ")
        kv = dict(t.split("=", 1) for t in toks)
        if kind == "V":
            kv["frames"] = []
            vecs.append(kv)
        elif kind == "F":
            vecs[-1]["frames"].append(kv)
    return vecs


def test_text_and_json_vectors_say_the_same():
    txt = _read_txt_vectors()
    js = json.loads((FW / "vectors" / "frames.json").read_text())["vectors"]
    assert len(txt) == len(js) >= 30
    for t, j in zip(txt, js):
        assert t["name"] == j["name"]
        assert t["wire"] == j["wire"]
        assert int(t["ok"]) == j["ok"] == len(j["frames"])
        for tf, jf in zip(t["frames"], j["frames"]):
            assert int(tf["seq"]) == jf["seq"] and tf["type"] == jf["type"]
            assert tf["payload"].replace("-", "") == jf["payload"]


def _codes() -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    with open(FW / "codes.csv", newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["kind"], {})[row["name"]] = int(row["code"], 0)
    return out


def test_no_single_bit_error_on_the_wire_can_make_a_stop_byte():
    b = _codes()["byte"]
    stop, mask = b["STOP"], b["ESC_MASK"]
    escaped = {b["FLAG"], b["ESC"], stop} | {stop ^ (1 << i) for i in range(8)}
    on_wire = {b["FLAG"], b["ESC"]} | (set(range(256)) - escaped) | {x ^ mask for x in escaped}
    assert stop not in on_wire
    assert all(bin(x ^ stop).count("1") >= 2 for x in on_wire)


def test_codes_are_unique_and_lcd_texts_fit():
    for kind, names in _codes().items():
        assert len(set(names.values())) == len(names), kind
    with open(FW / "codes.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["kind"] == "state":
                assert 0 < len(row["lcd"]) <= 8
            if row["kind"] == "error":
                assert 0 < len(row["lcd"]) <= 12


def test_sketch_opens_in_the_arduino_ide():
    # the IDE wants <folder>/<folder>.ino; top-level .c files must not bring a second main()
    assert (FW / "firmware.ino").exists()
    for src in FW.glob("*.c"):
        text = src.read_text()
        assert not re.search(r"\bint\s+main\s*\(", text), src.name
        assert not re.search(r"\bSerial\b", text), src.name


ARDUINO_CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")


@needs_avr
def test_sketch_builds_and_links_against_the_arduino_core_like_the_ide(build_dir: Path):
    if not ARDUINO_CORE.is_dir():
        pytest.skip("arduino-core-avr not installed (./dev.sh setup installs it)")
    r = make(build_dir, "arduino")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    elf = build_dir / "arduino" / "firmware.ino.elf"
    syms = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    # the core's own serial driver (and its USART interrupt) must not have been pulled in
    assert not re.search(r"\bSerial\b|HardwareSerial", syms)
    assert re.search(r"\bserial_init\b", syms) and re.search(r"\b__vector_18\b", syms)
    # and that image works: the simavr smoke run passes on it too
    if Path("/usr/include/simavr/sim_avr.h").exists():
        r = make(build_dir, "sim-stack", f"SIM_ELF={elf}")
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        assert "segments executed 60" in r.stdout


@needs_avr
def test_image_runs_in_simavr_and_its_stack_keeps_ram_under_75_percent(
    built: Path, build_dir: Path
):
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        pytest.skip("libsimavr-dev not installed")
    r = make(build_dir, "sim-stack")
    print(r.stdout[-1500:])
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    m = re.search(r"stack high-water (\d+) bytes", r.stdout)
    assert m, r.stdout
    stack = int(m[1])
    out = subprocess.run(
        ["avr-size", "-A", str(built / "esaco.elf")], capture_output=True, text=True, check=True
    ).stdout
    sizes = {k: int(v) for k, v in re.findall(r"^\.(\w+)\s+(\d+)", out, re.M)}
    static = sizes.get("data", 0) + sizes.get("bss", 0) + sizes.get("noinit", 0)
    print(
        f"static RAM {static} B + measured stack {stack} B = {static + stack} B "
        f"({100 * (static + stack) / RAM_BYTES:.1f}%)"
    )
    assert 40 < stack < 400
    assert static + stack <= 0.75 * RAM_BYTES
