"""Model names that used to break the generated C: internal names live in a namespace no model
prefix reaches, no header shadows a system header, and codegen without --compile still proves the
files compile."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.build import build_capsule_model
from hybrid_collision.codegen.naming import c_prefix


@pytest.fixture(scope="module")
def capsules():
    return build_capsule_model(hc.load_config("solo12"), hc.load_robot("solo12"))


@pytest.mark.parametrize("name, prefix", [("hc_eval", "hc_eval"), ("hc call", "hc_call"), ("HCi", "hci"),
                                          ("math", "math_model"), ("time", "time_model"), ("stdio", "stdio_model")])
def test_names_that_clashed_compile_and_agree(capsules, tmp_path, name, prefix):
    assert c_prefix(name) == prefix
    lib = hc.generate_c(capsules, tmp_path, name=name)  # strict C89 flags, -I the output folder
    assert lib.prefix == prefix and lib.code.h_path.name == f"{prefix}.h"
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (50, 12))
    ref = capsules.set_backend("numpy").evaluate(q)
    np.testing.assert_allclose(lib.evaluate(q).distances, ref.distances, rtol=0, atol=1e-12)


def test_generated_internal_names_are_out_of_the_model_namespace(capsules, tmp_path):
    code = hc.generate_c(capsules, tmp_path, compile=False)
    source = code.c_path.read_text()
    statics = {line.split("(")[0].split()[-1] for line in source.splitlines() if line.startswith("static ")}
    assert statics and all(s.startswith("HCi_") for s in statics), statics
    assert "#define HC_" not in source  # internal macros are HCi_ too; public macros are <PREFIX>_


def test_codegen_without_compile_checks_the_files_compile(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hybrid_collision", "codegen", "solo12", "-o", str(tmp_path),
                           "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["syntax_checked"] is True and "library" not in info
    assert not list(tmp_path.glob("*.so"))


def test_codegen_without_compile_reports_broken_c(capsules, tmp_path, monkeypatch):
    """A compiler that rejects the files (here: one that refuses everything) fails codegen."""
    monkeypatch.setenv("CC", "false")
    with pytest.raises(hc.codegen.CompileError):
        hc.generate_c(capsules, tmp_path, compile=False)
