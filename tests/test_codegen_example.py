"""The C example (examples/c): builds with its Makefile against generated C and prints what the
Python model computes."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.build import build_capsule_model
from hybrid_collision.codegen.model_codegen import generate_c
from hybrid_collision.controller import SafetyController

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "c"
Q = np.array([-0.5, 0.6, -1.2, 0.5, 0.6, -1.2, 0.1, -0.7, 1.3, -0.1, -0.7, 1.3])
V = np.array([-0.2, 0.0, 0.1, 0.2, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_example_controller_builds_and_agrees(solo12, tmp_path):
    model = build_capsule_model(hc.load_config("solo12"), solo12)
    code = generate_c(model, tmp_path / "gen", compile=False)
    assert code.prefix == "solo12"
    out = tmp_path / "controller_example"
    proc = subprocess.run(["make", "-s", "-C", str(EXAMPLE), f"GEN_DIR={code.c_path.parent}", f"OUT={out}", "run"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    ref = model.evaluate(Q)
    got = dict(re.findall(r"^pair (\S+) d=(\S+)", text, re.MULTILINE))
    assert list(got) == ref.pair_names
    np.testing.assert_allclose([float(got[p]) for p in ref.pair_names], ref.distances, rtol=0, atol=1e-8)
    rows = re.findall(r"^pair \S+ d=\S+ dd/dq0=(\S+)", text, re.MULTILINE)
    np.testing.assert_allclose([float(r) for r in rows], ref.jacobians[:, 0], rtol=0, atol=1e-8)
    joints = re.findall(r"^tau (\S+) safety=(\S+)", text, re.MULTILINE)
    assert [j for j, _ in joints] == model.joint_names
    tau = [float(t) for _, t in joints]
    expected = SafetyController(model).torque(Q, V)
    assert np.abs(expected).max() > 0.1  # the example state activates the safety layer
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-8)
    assert "nan q -> code 1, tau[0]=0" in text
