"""Progress through the ``hybrid_collision`` logger: the ``progress`` argument, log bars, the CLI's handler."""

import logging
import re

import pytest

from hybrid_collision import logs
from hybrid_collision.cli import main

PAIR = "base_link:FL_UPPER_LEG"
ELAPSED = re.compile(r"^\[ *\d+\.\d s\] ")


def test_report_reads_progress_one_way(caplog):
    got = []
    with caplog.at_level(logging.INFO, logger=logs.LOGGER_NAME):
        logs.report(False, "never")
        logs.report(got.append, "to the callable")
        logs.report(None, "to the logger")
    assert got == ["to the callable"]
    assert [r.getMessage() for r in caplog.records] == ["to the logger"]
    assert caplog.records[0].name == "hybrid_collision" and caplog.records[0].levelno == logging.INFO


def test_log_bar_counts_the_share_done_and_estimates_the_rest(caplog, monkeypatch):
    monkeypatch.setattr(logs, "LOG_BAR_INTERVAL", 0.0)  # a line at every update
    monkeypatch.setattr(logs, "_is_terminal", lambda: False)
    with caplog.at_level(logging.INFO, logger=logs.LOGGER_NAME):
        with logs.progress_bar(None, "fitting", total=4, unit="it") as bar:
            bar.set_postfix_str("base fit")
            bar.update(2)
            bar.update(2)
        bar.update(1)  # after close: silent
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0].startswith("fitting: base fit: 0 it/4 (0 %)")
    assert lines[1].startswith("fitting: base fit: 2 it/4 (50 %), ~") and " s left, " in lines[1]
    assert lines[2].startswith("fitting: base fit: 4 it/4 (100 %), ") and "left" not in lines[2]
    assert lines[-1].endswith("(done)") and len(lines) == 4


def test_bar_off_and_on_a_terminal(monkeypatch, caplog):
    def disabled(progress) -> bool:
        bar = logs.progress_bar(progress, "x")
        off = bar.disable
        bar.close()
        return off

    monkeypatch.setattr(logs, "_is_terminal", lambda: True)
    with caplog.at_level(logging.INFO, logger=logs.LOGGER_NAME):
        assert not disabled(None)  # tqdm on a terminal
        assert disabled(False)
        monkeypatch.setattr(logs, "_is_terminal", lambda: False)
        assert disabled(False)
        assert not disabled(True)  # asked for: shown anyway
    assert caplog.records == []


def test_cli_logs_with_elapsed_time_off_a_terminal_and_quiet_silences(capsys, tmp_path):
    base = ["sample", "solo12", "--pair", PAIR, "--random", "300", "--surface", "30"]
    assert main(base + ["-o", str(tmp_path / "a.npz")]) == 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out.startswith("wrote ") and lines, err
    assert all(ELAPSED.match(line) for line in lines), err
    assert any(f"sampling {PAIR}: surface:" in line for line in lines)
    assert lines[-1].endswith("(done)")
    assert main(base + ["-o", str(tmp_path / "b.npz"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("wrote ") and err == ""
    assert logs.logger.handlers == [] and logs.logger.level == logging.NOTSET  # each command cleans up


def test_configure_installs_one_handler(capsys):
    try:
        logs.configure(elapsed=False)
        logs.configure(elapsed=False)
        assert len(logs.logger.handlers) == 1
        logs.logger.info("plain")
        logs.logger.warning("careful")
        logs.configure(quiet=True)
        logs.logger.info("hidden")
    finally:
        logs.unconfigure()
    assert capsys.readouterr().err == "plain\nwarning: careful\n"


@pytest.mark.parametrize("command", ["build", "sample", "train", "table1", "init", "demo"])
def test_long_commands_take_quiet(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "--quiet" in capsys.readouterr().out


def test_build_logs_the_fit_and_the_calibration_off_a_terminal(capsys, tmp_path):
    """A learned pair's steps each get a line with the elapsed time: the MLP's phases (with the share
    done), then the calibration, which is most of a build and was silent before."""
    from _configs import TINY_FL_SHOULDER_TOML, solo12_toml_head

    config = tmp_path / "tiny.toml"
    searched = TINY_FL_SHOULDER_TOML.replace("calibration = { search = false }", "")
    assert searched != TINY_FL_SHOULDER_TOML
    config.write_text(solo12_toml_head("tiny_logs") + searched)
    assert main(["build", str(config), "-o", str(tmp_path / "tiny.npz")]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert all(ELAPSED.match(line) for line in lines), lines
    mlp = [line for line in lines if "MLP [4,4,1]" in line]
    assert any("squared-error fit" in line for line in mlp) and mlp[-1].endswith("(done)"), mlp
    fitted = next(i for i, line in enumerate(lines) if "mlp fitted in" in line)
    assert "calibrating its offset (a search of the collision surface" in lines[fitted]
    assert re.search(r"calibrated in \d+\.\d s: offset -?\d\.\d{4}, \d+ exact checks", lines[fitted + 1])
