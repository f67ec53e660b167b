"""The examples' code paths on a tiny grid: what the variant study computes per run."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "example-systems" / "variant-study"))
import run_variants  # noqa: E402

H_MIN, CONTACT_TOL = 1e-7, 1e-8


def test_variant_study_runs_keep_the_iterative_film_off_the_bore(fmu, tmp_path):
    """One operating point of the study (120 bar, worn bore), the full model and its iterative
    variant on a coarse grid: finite results of one revolution; the iterative correction keeps
    the deformed film at h_min or above, the linear one (a penalty) lets it below."""
    point = run_variants.POINTS[1]
    results = {}
    for k in (0, 4):
        path = tmp_path / f"run-{k}.csv"
        job = (fmu, str(path), [12, 8], 1, "held_tube", point, run_variants.VARIANTS[k])
        run_variants.run(job)
        data = np.loadtxt(path, delimiter=",")
        assert data.shape == (360, len(run_variants.OUTPUTS)) and np.all(np.isfinite(data))
        results[k] = run_variants.summary(data)
    linear, iterative = results[0], results[4]
    assert iterative["h_min"] * 1e-6 >= H_MIN - CONTACT_TOL - 1e-12
    assert linear["h_min"] * 1e-6 < H_MIN
    assert "| 120bar | x |" in run_variants.table({("120bar", "x"): iterative})


def test_heat_example_settles_and_draws_its_figures(fmu, tmp_path):
    """The heat example's quick run (24 x 12 cells, at most 3 revolutions): finite results, the
    leakage warmer than the case oil at the reference point, and a figure per point."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "example-systems" / "heat"))
    import run_heat

    sys.argv = ["run_heat.py", "--fmu", fmu, "--quick", "--out", str(tmp_path)]
    run_heat.main()
    text = (tmp_path / "heat.md").read_text()
    assert text.count("| reference |") == 3 and text.count("| Tribo 120 bar |") == 3
    assert len(list(tmp_path.glob("temperatures-*.png"))) == 2
    row = next(line for line in text.splitlines() if line.startswith("| reference | heat"))
    t_leak = float(row.split("|")[7].split()[0])
    assert 44.5 < t_leak < 150.0


def test_measurement_comparison_recovers_the_known_shift_offset_and_lag(fmu, tmp_path):
    """Synthetic measurements (a simulated revolution, 20 revolutions of it shifted 7°, offset
    12 N, lagged 0.3 ms, drifting and noisy): the comparison finds them again."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "example-systems" / "measurement"))
    import run_compare

    r = run_compare.main(["--fmu", fmu, "--quick", "--out", str(tmp_path)])
    truth = run_compare.TRUTH
    assert abs(r["shift_deg"] - truth["shift_deg"]) < 0.5, r["shift_deg"]
    assert abs(r["offset"] - truth["offset"]) < 0.5, r["offset"]
    assert abs(r["lag_s"] - truth["lag_s"]) < 0.05e-3, r["lag_s"]
    assert r["rms"] < truth["noise"]
    assert (tmp_path / "friction_histogram.png").exists()
