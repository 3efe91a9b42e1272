"""The command line under bad paths, impossible sizes, Ctrl-C, a closed stdout and --json errors:
exit code 2 (130 interrupted, 141 stdout closed) and one line naming the culprit, never a traceback."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _configs import default_sigint

import hybrid_collision as hc
from hybrid_collision.cli import main

PAIR = "base_link:FL_UPPER_LEG"
SOLO12_TOML = Path(hc.config.__file__).parent / "robots" / "solo12_paper.toml"


def fails(capsys, argv, message, kind="InputError"):
    """``argv`` exits 2 with ``message`` on stderr and, with --json, ``{"error", "kind"}`` on stdout."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err and "Traceback" not in captured.err
    assert captured.out == ""
    assert main([*argv, "--json"]) == 2
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert set(out) == {"error", "kind"} and message in out["error"] and out["kind"] == kind
    assert message in captured.err


def solo12_variant(tmp_path, old, new):
    """The built-in solo12_paper config with the first ``old`` replaced by ``new``, as a file."""
    text = SOLO12_TOML.read_text()
    assert old in text
    path = tmp_path / "variant.toml"
    path.write_text(text.replace(old, new, 1))
    return str(path)


# The robot, model or dataset named is missing too: the output path must be refused first.
@pytest.mark.parametrize(
    "argv, message",
    [
        (["codegen", "missing.npz", "-o", "{file}"], "-o '{file}' is a file, not a folder"),
        (["build", "solo13", "-o", "{dir}"], "-o '{dir}' is a folder, not a file"),
        (["train", "missing.npz", "--method", "mlp", "-o", "{dir}"], "-o '{dir}' is a folder, not a file"),
        (["train", "missing.npz", "--method", "mlp", "-o", "{file}/x.npz"], "lies under '{file}', a file"),
        (["bench", "missing.npz", "--out-dir", "{file}"], "--out-dir '{file}' is a file, not a folder"),
        (["table1", "--pairs", "bogus", "-o", "{file}"], "-o '{file}' is a file, not a folder"),
        (["demo", "solo13", "-o", "{file}"], "-o '{file}' is a file, not a folder"),
        (["demo", "solo13", "-o", "{file}/demo"], "lies under '{file}', a file"),
        (["sample", "solo13", "--pair", PAIR, "-o", "{dir}"], "-o '{dir}' is a folder, not a file"),
        (["sample", "solo13", "--pair", PAIR, "-o", "{dir}/x.npz", "--plot", "{file}"],
         "--plot '{file}' is a file, not a folder"),
        (["simulate", "missing.npz", "--motion", "shoulder", "--plot", "{file}/x.png"], "lies under '{file}', a file"),
        (["simulate", "missing.npz", "--motion", "shoulder", "--plot", "{dir}"], "--plot '{dir}' is a folder"),
    ],
)
def test_bad_output_path_is_refused_before_any_work(capsys, tmp_path, argv, message):
    file, folder = tmp_path / "a_file", tmp_path / "a_folder"
    file.write_text("keep me")
    folder.mkdir()
    names = {"file": str(file), "dir": str(folder)}
    fails(capsys, [a.format(**names) for a in argv], message.format(**names))
    assert file.read_text() == "keep me" and list(folder.iterdir()) == []


def test_grid_that_cannot_fit_is_refused_up_front(capsys, tmp_path):
    out = tmp_path / "ds.npz"
    fails(capsys, ["sample", "solo12", "--pair", PAIR, "-o", str(out), "--random", "400", "--surface", "80",
                   "--grid", "100000"], "a 100000 × 100000 grid (1e+10 nodes) needs about 1.13 TB of memory")
    assert not out.exists()
    # the same refusal for a Python user of the grid functions, with the resolution that would fit
    with pytest.raises(hc.InputError, match=r"lower the grid resolution .* to at most about [\d,]+ per joint here"):
        hc.jointspace.grid_axes(hc.jointspace.JointBox(np.full(3, -3.0), np.full(3, 3.0), np.zeros(3, bool)), 100000)


def test_config_n_random_that_cannot_fit_is_refused_up_front(capsys, tmp_path):
    config = solo12_variant(tmp_path, "n_random = 20000", "n_random = 1000000000000")
    fails(capsys, ["sample", config, "--pair", PAIR, "-o", str(tmp_path / "ds.npz")],
          "a dataset of 1,000,000,000,000 random + 4,000 surface points needs about")
    assert main(["sample", config, "--pair", PAIR, "-o", str(tmp_path / "ds.npz")]) == 2
    assert "lower n_random" in capsys.readouterr().err


def test_duration_that_cannot_fit_is_refused_up_front(capsys):
    fails(capsys, ["simulate", "solo12", "--motion", "shoulder", "--duration", "1e7", "--backend", "numpy"],
          "simulating 1e+07 s (1e+10 steps of 0.001 s) needs about")
    assert main(["simulate", "solo12", "--motion", "shoulder", "--duration", "1e7", "--backend", "numpy"]) == 2
    assert "give a shorter duration (at most about" in capsys.readouterr().err


def test_negative_seed(capsys, tmp_path):
    # refused before the dataset is even read
    fails(capsys, ["train", "missing.npz", "--method", "fourier", "-o", str(tmp_path / "a.npz"), "--seed", "-1"],
          "seed must be an integer ≥ 0, got -1")


@pytest.mark.parametrize("flags, message", [
    (["--method", "mlp", "--n-support", "47"],
     "--n-support is an option of svr, not of --method mlp: drop it or choose --method svr"),
    (["--method", "svr", "--hidden", "8"], "--hidden is an option of mlp, not of --method svr"),
    (["--method", "fourier", "--tune-iter", "10"], "--tune-iter is an option of mlp, not of --method fourier"),
])
def test_a_flag_of_another_method_is_refused(capsys, tmp_path, flags, message):
    # refused before the dataset is read, instead of being dropped without a word
    fails(capsys, ["train", "missing.npz", *flags, "-o", str(tmp_path / "a.npz")], message)


def test_mirror_of_itself_names_the_pair(capsys, tmp_path):
    config = solo12_variant(tmp_path, 'mirror_of = "base_link:FL_UPPER_LEG"', 'mirror_of = "base_link:FR_UPPER_LEG"')
    fails(capsys, ["sample", config, "--pair", PAIR, "-o", str(tmp_path / "ds.npz")],
          "joint-space pair 'base_link:FR_UPPER_LEG': mirror_of names the pair itself", kind="ConfigError")


def test_usage_error_with_json(capsys):
    assert main(["evaluate", "solo12", "--bogus", "--json"]) == 2
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {"error": "unrecognized arguments: --bogus", "kind": "UsageError"}
    assert "usage:" in captured.err and "unrecognized arguments: --bogus" in captured.err


def test_ctrl_c_exits_130_without_traceback(tmp_path):
    out = tmp_path / "x.npz"
    proc = subprocess.Popen([sys.executable, "-m", "hybrid_collision", "sample", "solo12", "--pair", PAIR,
                             "-o", str(out), "--random", "200000", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    time.sleep(3)  # past start-up (imports), well inside the sampling
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert stderr.strip().splitlines()[-1] == "interrupted" and "Traceback" not in stderr
    assert json.loads(stdout) == {"error": "interrupted", "kind": "KeyboardInterrupt"}
    assert not out.exists()


def test_closed_stdout_exits_quietly():
    """`hybrid-collision evaluate … --json | head -1`, with the reader already gone."""
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([sys.executable, "-m", "hybrid_collision", "evaluate", "solo12", "--backend", "numpy",
                               "--q", *["0"] * 12, "--json"], stdout=write, stderr=subprocess.PIPE, text=True)
    finally:
        os.close(write)
    assert proc.returncode == 141
    assert proc.stderr == ""


def test_demo_json_error(capsys, tmp_path):
    fails(capsys, ["demo", "solo13", "-o", str(tmp_path / "demo")], "unknown robot config 'solo13'", kind="ConfigError")
    assert not (tmp_path / "demo").exists()


@pytest.mark.slow
def test_demo_json_prints_the_summary(capsys, tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "-o", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == json.loads((out / "summary.json").read_text())
    assert "[demo] wrote" in captured.err
