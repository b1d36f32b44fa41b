"""Every `kirin` help page prints (a subcommand's help text is an argparse format string: a bare "%" in it crashed
`kirin bench --help` with a TypeError)."""
from __future__ import annotations

import pytest

from kirin_addon.cli import all_commands, main


@pytest.mark.parametrize("argv", [[]] + sorted({(c[0],) for c in all_commands()}) + sorted(all_commands()))
def test_every_help_page_prints(argv, capsys):
    assert main([*argv, "--help"]) == 0
    assert "usage: kirin" in capsys.readouterr().out
