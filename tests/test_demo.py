"""End to end: `hybrid-collision demo --quick` into a temporary folder (slow: a few minutes)."""

import json

import pytest

from hybrid_collision.cli import main


@pytest.mark.slow
def test_demo_quick_end_to_end(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert {"capsules", "table1", "simulate", "bench"} <= set(summary)
    # zero false negatives on every learned pair's held-out grid
    assert all(row["false_negatives"] == 0 for row in summary["table1"]["rows"])
    # zero mesh-collision steps with the safety layer, collisions without it
    runs = {(r["motion"], r["safety"]): r for r in summary["simulate"]}
    assert all(runs[m, True]["collision_steps"] == 0 for m in ("crossing-feet", "shoulder"))
    assert all(runs[m, False]["collision_steps"] > 0 for m in ("crossing-feet", "shoulder"))
    # the compiled C equals the Python model
    c = summary["codegen"]
    assert c["max_abs_distance_error"] < 1e-10 and c["max_abs_jacobian_error"] < 1e-10
    assert c["max_abs_torque_error"] < 1e-9
    # every capsule contains every vertex
    assert all(row["coverage_margin"] <= 1e-12 for row in summary["capsules"])
    # the report shows the run's own numbers and figures
    report = (out / "report.md").read_text()
    for name, fig in summary["figures"].items():
        assert (out / fig).is_file() and fig in report
    assert f"{summary['bench']['c_us']:.3f} µs" in report
    # a re-run reuses the cached model
    assert main(["demo", "--quick", "-o", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["model"]["cached"] is True
