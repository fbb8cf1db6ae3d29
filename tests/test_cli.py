"""The command line: one spelling of the media accepted everywhere, and --version."""

import subprocess
import sys

import mpsflow as mf
import pytest
from mpsflow.cli import parser


@pytest.mark.parametrize("written", ["gravel1", "gravel_1", "GRAVEL_1", "Gravel-1"])
def test_paper_and_seepage_take_either_spelling_of_a_medium(written):
    # each command keeps its own spelling (the paper's CSV rows say gravel1; seepage names
    # mpsflow.media.GRAVEL_1) whatever the user writes
    assert parser().parse_args(["paper", "--medium", written]).medium == ["gravel1"]
    assert parser().parse_args(["seepage", "--medium", written]).medium == "gravel_1"


def test_an_unknown_medium_is_refused_listing_the_media(capsys):
    with pytest.raises(SystemExit) as stop:
        parser().parse_args(["paper", "--medium", "sand"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "'sand' is not a medium" in err and "gravel1, gravel2, glass_beads" in err


def test_version_is_printed_not_taken_for_an_option_of_the_main_job():
    out = subprocess.run([sys.executable, "-m", "mpsflow", "--version"], capture_output=True, text=True, check=True).stdout
    assert out.strip() == f"mpsflow {mf.__version__}"


@pytest.mark.parametrize("command", [[], ["seepage"], ["paper"], ["run"], ["study"]])
def test_help_is_plain_text(command, capsys):
    # the descriptions are docstrings: their reST roles and backquotes must not reach the terminal
    with pytest.raises(SystemExit):
        parser().parse_args([*command, "--help"])
    text = capsys.readouterr().out
    assert "usage: mpsflow" in text
    for markup in ("``", ":mod:", ":func:", ":class:", ":meth:"):
        assert markup not in text, markup


def test_the_top_help_names_the_main_job_the_readme_names(capsys):
    with pytest.raises(SystemExit):
        parser().parse_args(["--help"])
    assert "mpsflow paper --medium gravel1" in capsys.readouterr().out
