"""CI takes its package archives from the host's apt sources (.ci/host-archives), read by apt
itself: one-line and deb822 entries, options, several URIs, disabled stanzas and ignored files."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / ".ci" / "host-archives"

pytestmark = pytest.mark.skipif(shutil.which("apt-get") is None, reason="apt-get not installed")


def archives(tmp_path: Path, sources_list: str, parts: dict[str, str], suite: str = "bookworm"):
    """Run the script against sample sources; return (exit status, {kind: uri}, stderr)."""
    (tmp_path / "sources.list").write_text(sources_list)
    d = tmp_path / "sources.list.d"
    d.mkdir()
    for name, text in parts.items():
        (d / name).write_text(text)
    lists = tmp_path / "lists"
    (lists / "partial").mkdir(parents=True)
    r = subprocess.run(
        [
            str(SCRIPT),
            suite,
            "-o",
            f"Dir::Etc::sourcelist={tmp_path / 'sources.list'}",
            "-o",
            f"Dir::Etc::sourceparts={d}",
            "-o",
            f"Dir::State::Lists={lists}",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    found = dict(line.split(" ", 1) for line in r.stdout.splitlines())
    return r.returncode, found, r.stderr


def test_one_line_entries_with_options_give_the_main_updates_and_security_archives(tmp_path):
    rc, found, _ = archives(
        tmp_path,
        "# a comment\n"
        "deb-src http://src.example.org/debian bookworm main\n"
        "deb [arch=amd64 signed-by=/k.gpg] http://mirror.example.org/debian/ bookworm main\n"
        "deb http://mirror.example.org/debian bookworm-updates main\n"
        "deb http://sec.example.org/debian-security bookworm-security main\n",
        {},
    )
    assert rc == 0
    assert found == {
        "main": "http://mirror.example.org/debian",
        "updates": "http://mirror.example.org/debian",
        "security": "http://sec.example.org/debian-security",
    }


def test_deb822_stanzas_skip_disabled_ones_and_files_apt_ignores(tmp_path):
    rc, found, _ = archives(
        tmp_path,
        "",
        {
            "a.sources": "Types: deb\nURIs: http://off.example.org/debian\nSuites: bookworm\n"
            "Components: main\nEnabled: no\n\n"
            "Types: deb deb-src\nURIs: https://m1.example.org/debian\n http://m2.example.org/d\n"
            "Suites: bookworm bookworm-security\nComponents: main\n",
            "z.list.disabled": "deb http://ignored.example.org/debian bookworm main\n",
        },
    )
    assert rc == 0
    assert found == {
        "main": "https://m1.example.org/debian",
        "security": "https://m1.example.org/debian",
    }


def test_a_host_without_a_debian_archive_is_one_clear_line_and_exit_1(tmp_path):
    rc, found, err = archives(
        tmp_path, "deb https://packages.example.com/apt cloud-sdk-bookworm main\n", {}
    )
    assert rc == 1 and found == {}
    assert len(err.strip().splitlines()) == 1 and "no Debian archive" in err


def test_a_file_archive_is_not_taken_since_the_root_cannot_reach_it(tmp_path):
    rc, found, _ = archives(
        tmp_path,
        "deb file:/srv/mirror bookworm main\ndeb http://m.example.org/debian bookworm main\n",
        {},
    )
    assert rc == 0 and found["main"] == "http://m.example.org/debian"


def test_the_repository_names_no_package_archive():
    ci = (SCRIPT.parent / "run").read_text() + SCRIPT.read_text()
    assert "deb.debian.org" not in ci and "http://" not in ci and "https://" not in ci
