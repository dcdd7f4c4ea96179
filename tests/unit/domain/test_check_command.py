"""`python -m ozmimic.domain` validates a domain file for its author."""

import subprocess
import sys
from pathlib import Path

from ozmimic.domain.__main__ import main
from ozmimic.domain.loader import DOMAINS_DIR


def test_valid_file_is_summarised(capsys) -> None:
    assert main([str(DOMAINS_DIR / "museum.toml")]) == 0
    out = capsys.readouterr().out
    assert "museum: valid" in out and "9 system acts in 6 summary acts" in out
    assert "learnable: g_more, g_quest, u_more, u_quest" in out


def test_invalid_file_fails_with_the_reason(tmp_path: Path, capsys) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text(
        (DOMAINS_DIR / "museum.toml")
        .read_text()
        .replace('parents = ["g_more"]', 'parents = ["g_moar"]')
    )
    assert main([str(broken)]) == 1
    err = capsys.readouterr().err
    assert str(broken) in err and "missing parent 'g_moar'" in err


def test_runs_as_a_module() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "ozmimic.domain", "museum"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0 and "museum: valid" in done.stdout
