"""Progress bars outside a terminal: whole lines, a few per run, never a redraw."""

import io

import mpsflow as mf
from mpsflow import progress


def test_a_run_logged_to_a_file_writes_whole_lines_and_few_of_them(capsys):
    sim = mf.cases.dam_break(spacing=0.02)
    sim.run(until=0.3, progress=True)  # 176 steps, updated every chunk: a terminal bar would redraw each time
    print("result line")
    captured = capsys.readouterr()
    assert "\r" not in captured.err and "\x1b" not in captured.err
    lines = captured.err.splitlines()
    # the first line and the last (at the end), and one per LOG_INTERVAL seconds between (this run
    # takes well under one)
    assert 1 <= len(lines) <= 3, lines
    assert "176/176" in lines[-1]
    assert captured.out == "result line\n"  # the results are not mixed with the bar


def test_redraws_and_cursor_moves_become_lines():
    out = io.StringIO()
    lines = progress._Lines(out)
    lines.write("\rsweep: 1/7")
    lines.write("\x1b[A\rrun: 50%\n")
    lines.write("\r")
    assert out.getvalue() == "sweep: 1/7\nrun: 50%\n"
    assert not progress.interactive(out)
