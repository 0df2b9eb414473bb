"""`esaco-tui SCENARIO` with bad input: one line naming the file and what is wrong, status 2."""

from __future__ import annotations

from esaco_tui.app import main


def test_missing_unreadable_and_non_toml_files_are_one_line_errors(tmp_path, capsys):
    junk = tmp_path / "junk.toml"
    junk.write_text("x = = 1")
    cases = {
        str(tmp_path / "nope.toml"): "(file): no such file",
        str(tmp_path): "(file): is a directory",
        str(junk): "(syntax): not valid TOML",
    }
    for path, what in cases.items():
        assert main([path]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"esaco-tui: {path}: ") and what in err[0]
