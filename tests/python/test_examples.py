"""The examples' code paths on a tiny grid: what the variant study computes per run."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "example-systems" / "variant-study"))
import run_variants  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "example-systems"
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


def test_pressure_sensors_lag_the_film_more_with_a_larger_volume(fmu, tmp_path):
    """The sensor example on a coarse grid: every sensor stays within the film's range at its
    hole (sampled each degree: within 1 % of it); with a thousand times the sensor volume each
    lags at least as far and swings less."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "example-systems" / "measurement"))
    import sensor_pressures

    common = ["--fmu", fmu, "--grid", "16", "8", "--out", str(tmp_path)]
    default = sensor_pressures.main(common)
    slow = sensor_pressures.main(common + ["--volume-scale", "1000"])
    assert (tmp_path / "sensor_pressures.png").exists()
    for d, s in zip(default, slow):
        for r in (d, s):
            (lo, hi), margin = r["film_bar"], 0.01 * (r["film_bar"][1] - r["film_bar"][0])
            assert lo - margin <= r["sensor_bar"][0] <= r["sensor_bar"][1] <= hi + margin, r
        assert s["lag_deg"] >= d["lag_deg"]
        assert s["sensor_bar"][1] - s["sensor_bar"][0] < d["sensor_bar"][1] - d["sensor_bar"][0]


def test_a_tiny_efficiency_map_runs_on_a_local_dask_cluster_and_resumes(fmu, tmp_path, capsys):
    """Four operating points (two speeds, two pressures) on a coarse grid, two worker
    processes: every point stored with its revolution means and per-angle curves, the map's CSV
    and figure written; the leakage rises with the pressure and the gaps' efficiency lies in
    (0, 1); a rerun computes nothing and gives the same map."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "example-systems" / "efficiency-map"))
    import run_map

    argv = ["--fmu", fmu, "--speeds", "1500", "2500", "--pressures", "100", "320", "--grid", "16", "8",
            "--max-revolutions", "3", "--tol", "0.05", "--out", str(tmp_path), "--workers", "2"]
    first = run_map.main(argv)
    assert len(first) == 4 and (tmp_path / "map.csv").exists() and (tmp_path / "map.png").exists()
    assert len(list((tmp_path / "points").glob("*.json"))) == 4
    by_point = {(r["point"]["speed_rpm"], r["point"]["p_hp_bar"]): r for r in first}
    for speed in (1500.0, 2500.0):
        low, high = by_point[(speed, 100.0)], by_point[(speed, 320.0)]
        assert high["pump"]["Q_leak"] > low["pump"]["Q_leak"] > 0.0
    for r in first:
        assert 1 <= r["revolutions"] <= 3 and len(r["per_angle"]["F_friction"]) == 360
        assert 0.0 < r["pump"]["eta_gaps"] < 1.0 and 0.0 < r["pump"]["eta_vol_gaps"] < 1.0
        assert np.all(np.isfinite(r["per_angle"]["P_loss"]))
        assert r["T_leak_C"] is None  # no heat: no leakage temperature
    capsys.readouterr()
    again = run_map.main(argv)
    assert "4 stored, 0 to run" in capsys.readouterr().out
    assert [r["pump"] for r in again] == [r["pump"] for r in first]

    # The map mode reads the map's gap_map.csv: at a point of the map it gives the stored
    # curve back; between points it interpolates; a map made with other parameters, or an
    # operating point outside it, is refused.
    from fmpy import simulate_fmu

    gap_map = tmp_path / "gap_map.csv"
    assert gap_map.exists()

    def map_mode(speed_rpm, p_hp_bar, **start):
        omega = speed_rpm * np.pi / 30.0
        h = np.radians(1.0) / omega
        res = simulate_fmu(fmu, stop_time=360 * h, output_interval=h, output=["F_friction", "Q_leak", "P_loss"],
                           start_values={"model_mode": 2, "map_file": str(gap_map), "shaft_speed": omega,
                                         "p_HP": p_hp_bar * 1e5, **start})
        return {n: np.asarray(res[n][1:361], float) for n in ("F_friction", "Q_leak", "P_loss")}

    node = map_mode(1500.0, 320.0)
    stored = by_point[(1500.0, 320.0)]["per_angle"]
    for name in ("F_friction", "Q_leak", "P_loss"):
        assert np.allclose(node[name], stored[name], rtol=1e-9, atol=1e-12 * np.abs(stored[name]).max()), name
    between = map_mode(2000.0, 210.0)
    corners = [by_point[(n, p)]["per_angle"]["Q_leak"] for n in (1500.0, 2500.0) for p in (100.0, 320.0)]
    assert np.all(between["Q_leak"] >= np.min(corners, axis=0) - 1e-15)
    assert np.all(between["Q_leak"] <= np.max(corners, axis=0) + 1e-15)
    for start in ({"d_K": 19.0e-3}, {"shaft_speed": 3000.0 * np.pi / 30.0}, {"map_file": ""}):
        with pytest.raises(Exception):
            map_mode(1500.0, 320.0, **start)


def test_the_nine_piston_pump_runs_alike_on_libcosim_and_fmpy_and_builds_up_its_chambers(fmu, tmp_path):
    """The same pump (chambers built up, neighbours connected, the circuit FMU's line or a
    pressure source) on both masters: equal to the bit; over a revolution the line settles
    where its load passes the delivered flow, and the efficiencies lie where the chambers'
    compression and the gaps put them."""
    sys.path.insert(0, str(EXAMPLES / "nine-piston-pump"))
    import run_pump

    common = ["--fmu", str(fmu), "--circuit-fmu", str(Path(fmu).with_name("PistonGapCircuit.fmu")),
              "--grid", "16", "8"]
    for circuit in ["line", "source"]:
        short = ["--circuit", circuit, "--revolutions", "0.05", "--out", str(tmp_path / circuit)]
        a, _, _ = run_pump.main(common + short + ["--master", "libcosim"])
        b, _, _ = run_pump.main(common + short + ["--master", "fmpy"])
        assert a.keys() == b.keys()
        for name in a:
            assert np.array_equal(a[name], b[name]), (circuit, name, np.abs(a[name] - b[name]).max(axis=0))
    res, pistons, table = run_pump.main(common + ["--master", "fmpy", "--revolutions", "1", "--out", str(tmp_path / "rev")])
    (row,) = table
    # The line: what its load orifice passes is what the chambers deliver (the load chosen
    # for 320 bar at the swept flow; the pump delivers about 3 % less, so about 6 % less
    # pressure), and its chambers reach it over each displacement stroke.
    circuit = res["circuit"]
    c = {name: i for i, name in enumerate(run_pump.CIRCUIT_OUTPUTS)}
    last = slice(-90, None)
    assert np.isclose(circuit[last, c["Q_load_mean"]].mean(), circuit[last, c["Q_in_total"]].mean(), rtol=0.02)
    assert 280e5 < circuit[-1, c["p_HP"]] < 320e5
    # The case drain of a step: the gaps' leakage of the step before (the Jacobi coupling).
    assert np.isclose(circuit[-1, c["Q_drain"]], pistons[-2, :, run_pump.COL["Q_leak_mean"]].sum())
    p = pistons[:, :, run_pump.COL["p_chamber"]]
    assert np.all(p.max(axis=0) > 0.9 * circuit[:, c["p_HP"]].min())
    assert 0.95 < row["eta_vol"] < 0.99 and 0.995 < row["eta_vol_gaps"] < 1.0
    assert 0.9 < row["eta_hm"] < 1.0 and 0.98 < row["eta_hm_gaps"] < 1.0
    assert (tmp_path / "rev" / "pump.png").stat().st_size > 0
    # The same pump with the chambers built up in the circuit FMU (the pistons take their
    # p_DC, the circuit their leakage): in the second revolution within 0.1 % of the
    # chambers in the pistons in delivered flow and line pressure, 1 % in leakage.
    rows = {}
    for chambers in ["pistons", "circuit"]:
        _, _, table = run_pump.main(common + ["--master", "fmpy", "--chambers", chambers, "--revolutions", "2",
                                              "--out", str(tmp_path / chambers)])
        rows[chambers] = table[1]
    a, b = rows["pistons"], rows["circuit"]
    for key, tol in [("Q_delivered_l_min", 1e-3), ("p_hp_bar", 1e-3), ("Q_leak_l_min", 1e-2), ("eta_total", 1e-3)]:
        assert np.isclose(a[key], b[key], rtol=tol), (key, a[key], b[key])
