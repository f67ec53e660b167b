"""The PistonGap FMU as an importer that nobody here wrote (fmpy) sees it."""

from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from pistongap_sim import OUTPUTS, reference_inputs, valve_plate_pressure

# Reference pump (reference-pump.md) and the FMU's default oil.
D_K, C, MU = 19.464e-3, 20e-6, 0.0185
L_MAX, L_MIN = 34.1e-3, 27.1e-3
R_B, OMEGA, BETA = 84.16e-3 / 2, 2500 * np.pi / 30, np.radians(14.0)
DP = 319e5
V_MAX = R_B * OMEGA * np.tan(BETA)  # largest stroke speed, 2.75 m/s


def q_concentric(length, dp=DP):
    """Pressure-driven leakage of the concentric annulus (validation.md)."""
    return np.pi * D_K * C**3 * dp / (12 * MU * length)


Q_COUETTE = np.pi * D_K * C * V_MAX / 2  # Couette flow of the sliding piston at V_MAX
F_PRESSURE_SHEAR = np.pi * D_K * C * DP / 2  # pressure-flow wall shear, concentric
F_COUETTE = MU * V_MAX * np.pi * D_K * L_MAX / C  # Couette drag, concentric, at V_MAX


def test_fmpy_validate_finds_no_problem(fmu):
    problems = validate_fmu(fmu)
    assert problems == [], problems


def test_model_description_declares_the_contract(fmu):
    md = read_model_description(fmu)
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "PistonGap"
    names = {v.name: v for v in md.modelVariables}
    for name in ["shaft_speed", "p_DC", "swash_angle"]:
        assert names[name].causality == "input"
    for name in ["F_friction", "M_friction", "Q_leak", "P_loss", "P_loss_mech", "P_loss_vol", "Q_leak_mean",
                 "P_loss_mean", "F_friction_mean", "V_leak", "E_loss", "h_min_film", "p_max_film", "e_DC_x",
                 "e_DC_y", "e_case_x", "e_case_y", "F_correction_ratio", "shaft_angle"]:
        assert names[name].causality == "output", name
    assert names["p_DC"].declaredType.unit == "Pa" and names["p_DC"].declaredType.displayUnit == "bar"
    assert names["shaft_speed"].declaredType.displayUnit == "rpm"
    assert all(v.description for v in md.modelVariables)
    assert float(md.defaultExperiment.stopTime) == pytest.approx(2 * np.pi / OMEGA)


@pytest.fixture(scope="module")
def revolution(fmu):
    sig, t_end = reference_inputs(1.0)
    return simulate_fmu(fmu, stop_time=t_end, output_interval=t_end / 360, input=sig, output=OUTPUTS)


def test_one_revolution_is_consistent_with_its_kinematics_and_integrals(revolution):
    for name in OUTPUTS:
        assert np.all(np.isfinite(revolution[name])), name
    t, deg = revolution["time"], np.degrees(revolution["shaft_angle"])
    assert revolution["shaft_angle"][-1] == pytest.approx(2 * np.pi, rel=1e-9)
    # The gap is longest at ODC and shortest at IDC (reference-pump.md: 34.1 and 27.1 mm).
    l_gap = revolution["l_gap"]
    assert l_gap[0] == pytest.approx(L_MAX, rel=1e-9)
    assert l_gap[np.argmin(abs(deg - 180))] == pytest.approx(L_MIN, rel=1e-3)
    # The volume and energy outputs are the integrals of the leakage and the loss.
    assert revolution["V_leak"][-1] == pytest.approx(np.trapezoid(revolution["Q_leak"], t), rel=0.02)
    assert revolution["E_loss"][-1] == pytest.approx(np.trapezoid(revolution["P_loss"], t), rel=0.02)
    # The eccentricities stay within the clearance (plus the correction's overlap).
    for name in ["e_DC_x", "e_DC_y", "e_case_x", "e_case_y"]:
        assert np.all(abs(revolution[name]) < C + 2e-6), name
    # The film pressure reaches at least the chamber pressure in the high-pressure stroke.
    hp = (deg > 30) & (deg < 150)
    assert np.all(revolution["p_max_film"][hp] >= 320e5 * 0.999)


def test_leakage_lies_within_the_closed_form_bounds(revolution):
    deg = np.degrees(revolution["shaft_angle"])
    q = revolution["Q_leak"]
    # High-pressure stroke, after the start-up from the centred piston: between the concentric
    # Poiseuille flow of the longest gap minus the Couette flow of the piston moving into the
    # bore, and the fully eccentric flow (2.5x, 2.7x with the correction overlap) of the
    # shortest gap plus the Couette flow.
    hp = (deg > 30) & (deg < 150)
    lo, hi = q_concentric(L_MAX) - Q_COUETTE, 2.7 * q_concentric(L_MIN) + Q_COUETTE
    assert np.all((q[hp] > lo) & (q[hp] < hi)), (q[hp].min(), q[hp].max(), lo, hi)
    # Suction stroke: no pressure difference; the piston moving out drags oil to the case.
    lp = (deg > 200) & (deg < 340)
    assert np.all((q[lp] > 0) & (q[lp] < 2 * Q_COUETTE)), (q[lp].min(), q[lp].max(), Q_COUETTE)
    # Over the revolution the Couette flows in and out nearly cancel, and the chamber is at
    # high pressure half of the time: the mean leakage lies between the concentric flow of
    # the longest gap (an eccentric piston leaks more, never less) and the fully eccentric
    # flow (2.5x) of the shortest, over half a revolution.
    mean = revolution["V_leak"][-1] / revolution["time"][-1]
    lo, hi = 0.5 * q_concentric(L_MAX), 0.5 * 2.5 * q_concentric(L_MIN)
    assert lo < mean < hi, (mean, lo, hi)


def test_friction_lies_within_the_closed_form_bounds(revolution):
    deg = np.degrees(revolution["shaft_angle"])
    f = revolution["F_friction"]
    # High pressure: the pressure-flow wall shear pushes the piston out of the bore, and so
    # does the Couette drag of the piston moving in; eccentricity raises the drag, at most
    # 1/sqrt(1 - eps^2) = 7 for eps = 0.99.
    hp = (deg > 30) & (deg < 150)
    assert np.all((f[hp] > 0.5 * F_PRESSURE_SHEAR) & (f[hp] < F_PRESSURE_SHEAR + 7 * F_COUETTE)), (f[hp].min(), f[hp].max())
    # Suction: the piston moves out, the drag pulls it back in (negative), no pressure shear.
    lp = (deg > 200) & (deg < 340)
    assert np.all((f[lp] < 0) & (f[lp] > -7 * F_COUETTE)), (f[lp].min(), f[lp].max())
    # The losses are dissipation: positive, and the energy grows.
    assert np.all(revolution["P_loss"][1:] > 0)
    assert np.all(np.diff(revolution["E_loss"]) > 0)


def test_valve_plate_pressure_is_the_ideal_profile():
    deg = np.array([0, 10, 90, 170, 175, 180, 190, 270, 350, 355, 360])
    p = valve_plate_pressure(np.radians(deg)) / 1e5
    np.testing.assert_allclose(p, [160.5, 320, 320, 320, 240.25, 160.5, 1, 1, 1, 80.75, 160.5])


def test_nan_input_is_refused_with_an_error_status(fmu, capfd):
    sig, t_end = reference_inputs(0.05)
    sig["p_DC"][len(sig) // 2:] = np.nan
    with pytest.raises(Exception, match=r"fmi2SetReal failed with status 3 \(error\)"):
        simulate_fmu(fmu, stop_time=t_end, output_interval=t_end / 18, input=sig, output=["Q_leak"],
                     debug_logging=True)
    # fmpy's default logger prints the FMU's messages: the refusal names the variable and the
    # value. (fmpy's `logger=` option keeps the callback in a process-wide proxy, where a
    # test's own callback would dangle after the test: later tests crash.)
    assert "p_DC = NaN is not a finite number" in capfd.readouterr().out


def test_two_instances_in_one_process_give_identical_results(fmu, tmp_path):
    md = read_model_description(fmu)
    unzipdir = extract(fmu, str(tmp_path / "unzip"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slaves = []
    for name in ["piston1", "piston2"]:
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PistonGap", instanceName=name)
        s.instantiate()
        s.setInteger([vr["n_circ"], vr["n_axial"]], [36, 20])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append(s)
    omega = OMEGA
    h = np.radians(5.0) / omega
    outs = [vr[n] for n in ["Q_leak", "F_friction", "P_loss", "e_DC_x", "h_min_film"]]
    for k in range(36):
        p = float(valve_plate_pressure(omega * k * h))
        results = []
        for s in slaves:  # interleaved: one step of each
            s.setReal([vr["p_DC"], vr["shaft_speed"]], [p, omega])
            s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            results.append(s.getReal(outs))
        assert results[0] == results[1], (k, results)
    for s in slaves:
        s.terminate()
        s.freeInstance()


def _half_revolution(fmu, tmp_path, step_deg, ramped):
    """Half a revolution on the valve plate, the chamber pressure with its derivative
    (`ramped`) or held over each communication step: mean leakage and loss."""
    md = read_model_description(fmu)
    unzipdir = extract(fmu, str(tmp_path / f"unzip-{step_deg}-{ramped}"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PistonGap", instanceName="ramp")
    s.instantiate()
    s.setInteger([vr["n_circ"], vr["n_axial"]], [24, 12])
    s.setInteger([vr["time_stepping"]], [1])
    s.setReal([vr["angle_step_dead_centre"]], [np.radians(0.25)])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["p_DC"]], [float(valve_plate_pressure(0.0))])
    s.exitInitializationMode()
    h = np.radians(step_deg) / OMEGA
    n = int(round(180 / step_deg))
    q = e = 0.0
    for k in range(n):
        p0, p1 = (float(valve_plate_pressure(OMEGA * j * h)) for j in (k, k + 1))
        s.setReal([vr["p_DC"]], [p0])
        if ramped:
            s.setRealInputDerivatives([vr["p_DC"]], [1], [(p1 - p0) / h])
        s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        q_mean, p_mean = s.getReal([vr["Q_leak_mean"], vr["P_loss_mean"]])
        q, e = q + q_mean / n, e + p_mean / n
    s.terminate()
    s.freeInstance()
    return np.array([q, e])


def test_input_derivatives_follow_the_valve_plate_whatever_the_communication_step(fmu, tmp_path):
    """With its derivative the chamber pressure does not jump at the communication points:
    1° and 2° steps follow the valve plate's ramps alike (its corners lie on both), and on the
    same internal steps (0.25°) give the same means; held over each step, they do not."""
    assert read_model_description(fmu).coSimulation.canInterpolateInputs
    ramped = np.abs(_half_revolution(fmu, tmp_path, 2.0, True) / _half_revolution(fmu, tmp_path, 1.0, True) - 1)
    held = np.abs(_half_revolution(fmu, tmp_path, 2.0, False) / _half_revolution(fmu, tmp_path, 1.0, False) - 1)
    assert ramped.max() < 1e-6, ramped
    assert held.max() > 100 * max(ramped.max(), 1e-7), held


def test_input_derivatives_are_checked(fmu, tmp_path, capfd):
    md = read_model_description(fmu)
    unzipdir = extract(fmu, str(tmp_path / "unzip"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PistonGap", instanceName="checked")
    s.instantiate(loggingOn=True)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for bad, message in [
        (([vr["Q_leak"]], [1], [1.0]), "Q_leak is not an input"),
        (([vr["p_DC"]], [0], [1.0]), "order = 0 for p_DC"),
        (([vr["p_DC"]], [1], [float("nan")]), "p_DC = NaN is not finite"),
    ]:
        with pytest.raises(Exception, match="fmi2SetRealInputDerivatives failed"):
            s.setRealInputDerivatives(*bad)
        assert message in capfd.readouterr().out, message
    # Higher orders: a Warning, and the inputs move along their first derivatives only.
    s.setRealInputDerivatives([vr["p_DC"]], [2], [1e9])
    assert "the derivative of order 2 of p_DC is ignored" in capfd.readouterr().out
    # A derivative that carries the input beyond its range by the step's end: the step is
    # refused, naming it; the instance stays usable.
    h = np.radians(1.0) / OMEGA
    s.setRealInputDerivatives([vr["shaft_speed"]], [1], [-1e9])
    with pytest.raises(Exception, match="fmi2DoStep failed"):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    assert "shaft_speed" in capfd.readouterr().out
    s.setRealInputDerivatives([vr["shaft_speed"]], [1], [0.0])
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("mass_conserving", [False, True])
def test_standstill_without_swash_angle_is_the_concentric_annulus(fmu, mass_conserving):
    """No speed, no swash angle: no side load, the piston stays centred, and the FMU must give
    the closed forms of validation.md for the concentric annulus of the full bushing (with
    either cavitation model: the film is full)."""
    t_end = 2e-3
    sig = np.zeros(2, dtype=[("time", float), ("shaft_speed", float), ("p_DC", float), ("swash_angle", float)])
    sig["time"] = [0.0, t_end]
    sig["p_DC"] = 301e5
    # The closed form of the discretisation needs the exact pressure solve (direct), not
    # multigrid's default tolerance of 1e-6.
    res = simulate_fmu(fmu, stop_time=t_end, output_interval=t_end / 4, input=sig,
                       start_values={"pressure_solver": 1, "mass_conserving": mass_conserving},
                       output=["Q_leak", "Q_leak_DC", "F_friction", "M_friction", "P_loss_vol", "P_loss_mech", "e_DC_x", "shaft_angle"])
    dp = 300e5
    q = q_concentric(L_MAX, dp)
    np.testing.assert_allclose(res["Q_leak"], q, rtol=1e-9)
    np.testing.assert_allclose(res["Q_leak_DC"], q, rtol=1e-9)
    np.testing.assert_allclose(res["F_friction"], np.pi * D_K * C * dp / 2, rtol=1e-9)
    np.testing.assert_allclose(res["P_loss_vol"], q * dp, rtol=1e-9)
    assert np.all(np.abs(res["M_friction"]) < 1e-12) and np.all(res["shaft_angle"] == 0)
    assert np.all(np.abs(res["e_DC_x"]) < 1e-15)


STATE_SCRIPT = r"""
import sys, json
import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
fmu_dir, guid, state_file, t0, h, n = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6])
md = read_model_description(fmu_dir)
vr = {v.name: v.valueReference for v in md.modelVariables}
s = FMU2Slave(guid=guid, unzipDirectory=fmu_dir, modelIdentifier="PistonGap", instanceName="other-process")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
state = s.deSerializeFMUstate(open(state_file, "rb").read())
s.setFMUstate(state)
out = []
for k in range(n):
    t = t0 + k * h
    s.setReal([vr["p_DC"]], [320e5 if k % 4 < 2 else 1e5])
    s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    out.append(s.getReal([vr["Q_leak"], vr["F_friction"], vr["e_DC_x"], vr["V_leak"]]))
print(json.dumps([[float(x).hex() for x in row] for row in out]))
"""


@pytest.mark.parametrize("mass_conserving, heat, deformed",
                         [(False, False, False), (True, False, False), (False, True, False), (False, False, True)])
def test_serialized_state_continues_bit_for_bit_in_another_process(fmu, tmp_path, mass_conserving, heat, deformed):
    """With mass-conserving cavitation the state holds the void fraction too; with the film's
    energy on, the temperatures of film and solids and the revolution's collected heat; with
    deformation, the bodies' deformation, its rate and the coupling loop's secant pairs."""
    import json
    import subprocess
    import sys

    md = read_model_description(fmu)
    unzipdir = extract(fmu, str(tmp_path / "unzip"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PistonGap", instanceName="this-process")
    s.instantiate()
    s.setInteger([vr["n_circ"], vr["n_axial"]], [36, 20])
    s.setBoolean([vr["mass_conserving"]], [mass_conserving])
    if deformed:
        s.setBoolean([vr["deformation"]], [True])
    if heat:
        # Averaged film energy, Roelands oil, thermal deformation.
        s.setInteger([vr["film_energy"], vr["fluid_model"]], [2, 2])
        s.setBoolean([vr["thermal_deformation"]], [True])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    h = np.radians(2.0) / OMEGA
    # With heat, past the first update of the bodies (one revolution).
    for k in range(190 if heat else 10):
        s.setReal([vr["p_DC"]], [320e5])
        s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    start = 190 if heat else 10
    if heat:
        t_leak = s.getReal([vr["T_leak"], vr["T_piston_max"], vr["Q_heat_piston"]])
        assert 300 < t_leak[0] < 400 and t_leak[1] > 318.15, t_leak
    state = s.getFMUstate()
    (tmp_path / "state.bin").write_bytes(s.serializeFMUstate(state))
    s.freeFMUstate(state)
    here = []
    for k in range(12):
        s.setReal([vr["p_DC"]], [320e5 if k % 4 < 2 else 1e5])
        s.doStep(currentCommunicationPoint=(start + k) * h, communicationStepSize=h)
        here.append([float(x).hex() for x in s.getReal([vr["Q_leak"], vr["F_friction"], vr["e_DC_x"], vr["V_leak"]])])
    s.terminate()
    s.freeInstance()
    out = subprocess.run([sys.executable, "-c", STATE_SCRIPT, str(unzipdir), md.guid, str(tmp_path / "state.bin"), repr(float(start * h)), repr(float(h)), "12"],
                         capture_output=True, text=True, check=True)
    there = json.loads(out.stdout.strip().splitlines()[-1])
    assert there == here


BLOCK_SECTOR = str(Path(__file__).resolve().parents[2] / "example-systems" / "geometry" / "block_sector.msh")


def _standstill(fmu, **start_values):
    t_end = 1e-3
    sig = np.zeros(2, dtype=[("time", float), ("shaft_speed", float), ("p_DC", float), ("swash_angle", float)])
    sig["time"] = [0.0, t_end]
    sig["p_DC"] = 301e5
    return simulate_fmu(fmu, stop_time=t_end, output_interval=t_end / 2, input=sig,
                        start_values={"n_circ": 24, "n_axial": 12, "deformation": True, **start_values},
                        output=["Q_leak", "deformation_max"])


def test_bushing_mesh_from_a_gmsh_file_through_the_string_parameter(fmu):
    """The block sector (a String parameter naming a Gmsh file) deforms the gap several times
    more than the held tube; a path that does not exist is refused, naming the variable."""
    tube = _standstill(fmu)
    block = _standstill(fmu, bushing_mesh=BLOCK_SECTOR)
    assert np.all(np.isfinite(block["Q_leak"])) and np.all(np.isfinite(block["deformation_max"]))
    assert block["deformation_max"][-1] > 3 * tube["deformation_max"][-1]
    with pytest.raises(Exception):
        _standstill(fmu, bushing_mesh="/nonexistent/block.msh")
    # The same block meshed by the program (bushing_support = block_sector): the same
    # deformation to the two bodies' differences (through bores here, a floor under the bores
    # in the Gmsh body) and meshes; mesh without a file is refused.
    own = _standstill(fmu, bushing_support=2)
    assert own["deformation_max"][-1] == pytest.approx(block["deformation_max"][-1], rel=0.05)
    assert own["Q_leak"][-1] == pytest.approx(block["Q_leak"][-1], rel=0.05)
    with pytest.raises(Exception):
        _standstill(fmu, bushing_support=3)


def test_oil_table_from_a_csv_file_through_the_string_parameter(fmu, tmp_path):
    """A user's oil table (here constant properties on a grid up to 500 bar) enters through the
    String parameter oil_table: at standstill the leakage is the closed form of the concentric
    annulus with that oil; a table that does not fill its grid is refused."""
    rows = ["p_Pa,T_K,mu_Pa_s,rho_kg_m3"]
    for p in np.linspace(0.5e5, 500e5, 6):
        for t in (273.15, 323.15, 423.15):
            rows.append(f"{float(p)!r},{t!r},{MU!r},871.0")
    table = tmp_path / "oil.csv"
    table.write_text("\n".join(rows) + "\n")
    t_end = 2e-3
    sig = np.zeros(2, dtype=[("time", float), ("shaft_speed", float), ("p_DC", float), ("swash_angle", float)])
    sig["time"] = [0.0, t_end]
    sig["p_DC"] = 301e5
    run = lambda path: simulate_fmu(fmu, stop_time=t_end, output_interval=t_end / 4, input=sig,
                                    start_values={"pressure_solver": 1, "fluid_model": 3, "oil_table": str(path)},
                                    output=["Q_leak"])
    res = run(table)
    np.testing.assert_allclose(res["Q_leak"], q_concentric(L_MAX, 300e5), rtol=1e-9)
    broken = tmp_path / "broken.csv"
    broken.write_text("\n".join(rows[:-1]) + "\n")
    with pytest.raises(Exception):
        run(broken)


def test_fields_are_written_for_paraview_and_read_back(fmu, tmp_path):
    """The fields written every 10° (fields_folder, fields_every) read back with meshio: a
    structured grid on the piston surface whose pressure and film are those the outputs
    report at the same instant."""
    meshio = pytest.importorskip("meshio")
    step = np.radians(10.0) / OMEGA
    sig, _ = reference_inputs(0.25)
    folder = tmp_path / "fields"
    res = simulate_fmu(fmu, stop_time=9 * step, output_interval=step, input=sig,
                       start_values={"n_circ": 24, "n_axial": 12, "fields_folder": str(folder),
                                     "fields_every": np.radians(10.0)},
                       output=["p_max_film", "h_min_film", "shaft_angle", "l_gap"])
    pvd = (folder / "fields.pvd").read_text()
    files = sorted(folder.glob("fields_*.vtu"))
    assert len(files) == 10 and pvd.count("<DataSet") == 10, (len(files), pvd)
    last = meshio.read(files[-1])
    cells = {name: np.concatenate(v) for name, v in last.cell_data.items()}
    assert cells["pressure_Pa"].size == 24 * 12
    # On the piston surface, over the current gap.
    r = np.hypot(last.points[:, 0], last.points[:, 1])
    np.testing.assert_allclose(r, D_K / 2, rtol=1e-12)
    assert np.ptp(last.points[:, 2]) == pytest.approx(res["l_gap"][-1], rel=1e-12)
    # The same instant as the last outputs.
    assert cells["pressure_Pa"].max() == pytest.approx(res["p_max_film"][-1], rel=1e-12)
    assert cells["film_m"].min() == pytest.approx(res["h_min_film"][-1], rel=1e-12)
    # Rigid model: the film is the rigid film, no deformation; contact where h < h_min.
    np.testing.assert_array_equal(cells["film_m"], cells["film_rigid_m"])
    assert not cells["deformation_bushing_m"].any()
    assert np.all((cells["contact_stress_Pa"] > 0) == (cells["film_m"] < 0.1e-6))
    cav = cells["cavitated"] > 0
    assert np.all(cells["pressure_Pa"][cav] == pytest.approx(0.2e5))


def test_string_parameters_take_regular_files_only(fmu, tmp_path, capfd):
    """A device (endless) or a FIFO (would block) named by a String parameter is refused at
    initialisation, naming the parameter, at once."""
    import os
    import signal

    fifo = tmp_path / "fifo.msh"
    os.mkfifo(fifo)
    signal.alarm(60)  # fail rather than hang if a read blocks
    try:
        for value in ["/dev/zero", str(fifo), str(tmp_path)]:
            with pytest.raises(Exception):
                _standstill(fmu, bushing_mesh=value)
            out = capfd.readouterr().out
            assert f'bushing_mesh = "{value}": not a regular file' in out, out
        with pytest.raises(Exception):
            _standstill(fmu, fluid_model=3, oil_table="/dev/urandom")
        assert 'oil_table = "/dev/urandom": not a regular file' in capfd.readouterr().out
    finally:
        signal.alarm(0)


def test_impossible_films_are_warned_and_counted(fmu, capfd):
    """The rigid film penetrates the bore on the suction stroke at the reference point: each
    communication step reports it as a Warning and counts it."""
    step = np.radians(10.0) / OMEGA
    sig, _ = reference_inputs(0.75)
    res = simulate_fmu(fmu, stop_time=27 * step, output_interval=step, input=sig, debug_logging=True,
                       start_values={"n_circ": 24, "n_axial": 12},
                       output=["h_min_film", "penetrating_steps", "F_correction_ratio", "overloaded_steps"])
    out = capfd.readouterr().out
    assert np.any(res["h_min_film"] < 0)
    # A step whose end penetrates counts at least that internal step.
    assert np.all(res["penetrating_steps"][res["h_min_film"] < 0] >= 1)
    assert np.all(res["overloaded_steps"][res["F_correction_ratio"] > 1] >= 1)
    assert "the film penetrates the bore in" in out and "[WARNING]" in out, out[-2000:]


def test_a_grid_beyond_the_memory_limit_is_refused_when_set(fmu, capfd):
    """4096 x 4096 cells (about 10 GiB) is refused by the set call with its estimate; a lower
    memory_limit refuses a smaller grid (at the set call or, set after the grid, at
    initialisation)."""
    t_end = 1e-3
    sig = np.zeros(2, dtype=[("time", float), ("shaft_speed", float), ("p_DC", float), ("swash_angle", float)])
    sig["time"] = [0.0, t_end]
    sig["p_DC"] = 301e5
    with pytest.raises(Exception):
        simulate_fmu(fmu, stop_time=t_end, output_interval=t_end, input=sig,
                     start_values={"n_circ": 4096, "n_axial": 4096})
    out = capfd.readouterr().out
    assert "4096 x 4096 cells that needs about" in out and "memory_limit = 8192 MiB" in out, out
    with pytest.raises(Exception):
        simulate_fmu(fmu, stop_time=t_end, output_interval=t_end, input=sig,
                     start_values={"memory_limit": 16, "n_circ": 400, "n_axial": 400})
    assert "memory_limit = 16 MiB" in capfd.readouterr().out


def test_hd_integrated_refines_the_balance_through_the_fmu(fmu):
    """hd_model = integrated: the thin film's boxes refined inside the balance over a
    revolution at 10 degree steps: boxes and leaves reported, every box settled, the outputs
    finite, and the piston's motion no longer the standard model's."""
    step = np.radians(10.0) / OMEGA
    sig, _ = reference_inputs(1.0)
    out = ["P_loss", "e_DC_x", "hd_patches", "hd_refined_cells", "hd_support", "hd_unsettled"]
    run = lambda hd: simulate_fmu(fmu, stop_time=36 * step, output_interval=step, input=sig,
                                  start_values={"n_circ": 35, "n_axial": 25, "hd_model": hd, "hd_levels": 1},
                                  output=out)
    off, on = run(1), run(3)
    for name in out:
        assert np.all(np.isfinite(on[name])), name
    assert np.any(on["hd_patches"] > 0)
    assert np.all(on["hd_unsettled"] == 0)
    assert np.all((on["hd_support"] >= 0) & (on["hd_support"] <= 1))
    assert np.all(on["hd_refined_cells"][on["hd_patches"] > 0] > 0)
    assert not np.array_equal(off["e_DC_x"], on["e_DC_x"])


def test_hd_analysis_reports_patches_through_the_fmu(fmu):
    """hd_model = analysis: the patches of the rigid film's collapse over the suction stroke
    and the share of their load the refined films carry, in [0, 1]; the standard outputs are
    those of hd_model = off."""
    step = np.radians(30.0) / OMEGA
    sig, _ = reference_inputs(1.0)
    run = lambda hd: simulate_fmu(fmu, stop_time=12 * step, output_interval=step, input=sig,
                                  start_values={"n_circ": 35, "n_axial": 25, "hd_model": hd, "hd_levels": 1},
                                  output=["P_loss", "hd_patches", "hd_refined_cells", "hd_support", "hd_unsettled"])
    off, on = run(1), run(2)
    assert np.array_equal(off["P_loss"], on["P_loss"])
    assert np.all(off["hd_patches"] == 0)
    assert np.any(on["hd_patches"] > 0)
    assert np.all((on["hd_support"] >= 0) & (on["hd_support"] <= 1))
    assert np.all(on["hd_refined_cells"][on["hd_patches"] > 0] > 0)
