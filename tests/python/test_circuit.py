"""The pump circuit's FMU (PistonGapCircuit) as fmpy sees it: the same library and shell as
PistonGap, its line against closed forms, its refusals and its states."""

import numpy as np
from fmpy import read_model_description, simulate_fmu, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

RHO, CD, LAMINAR, A_LOAD = 871.0, 0.7, 1e4, 1.23e-5


def test_fmpy_validate_finds_no_problem_and_the_fmus_share_the_library(circuit_fmu, fmu):
    assert validate_fmu(circuit_fmu) == []
    md = read_model_description(circuit_fmu)
    assert md.coSimulation.modelIdentifier == "PistonGapCircuit"
    assert md.guid != read_model_description(fmu).guid
    names = {v.name: v for v in md.modelVariables}
    assert names["p_HP"].causality == "output" and names["Q_in_9"].causality == "input"


def test_the_line_settles_where_its_load_orifice_passes_the_flow(circuit_fmu):
    # 140 l/min into the line: p - p_tank from the orifice law (its laminar blend included).
    q = 140.0 / 6e4
    res = simulate_fmu(circuit_fmu, stop_time=0.6, output_interval=1e-3,
                       start_values={"Q_in_1": q / 2, "Q_in_9": q / 2, "p_start": 300e5},
                       output=["p_HP", "Q_load_mean", "Q_in_total"])
    dp = res["p_HP"][-1] - 1e5
    turbulent = 0.5 * RHO * (q / (CD * A_LOAD)) ** 2
    assert np.isclose(dp * dp / np.sqrt(dp * dp + LAMINAR**2), turbulent, rtol=1e-6)
    assert np.isclose(res["Q_load_mean"][-1], q, rtol=1e-6)
    assert np.isclose(res["Q_in_total"][-1], q)


def test_bad_values_are_refused_by_name_and_a_state_continues_bit_for_bit(circuit_fmu, capfd):
    md = read_model_description(circuit_fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(circuit_fmu)

    def slave(name):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="PistonGapCircuit",
                      instanceName=name)
        s.instantiate(loggingOn=True)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr["Q_in_1"], vr["p_start"]], [1e-3, 200e5])
        s.exitInitializationMode()
        return s

    a = slave("a")
    try:
        a.setReal([vr["Q_in_3"]], [float("nan")])
    except Exception:
        pass
    else:
        raise AssertionError("NaN accepted")
    assert "Q_in_3" in capfd.readouterr().out
    h = 1e-4
    a.doStep(0.0, h)
    state = a.serializeFMUstate(a.getFMUstate())
    ref = []
    for n in range(1, 30):
        a.doStep(n * h, h)
        ref.append(a.getReal([vr["p_HP"]])[0])
    b = slave("b")
    b.setFMUstate(b.deSerializeFMUstate(state))
    again = []
    for n in range(1, 30):
        b.doStep(n * h, h)
        again.append(b.getReal([vr["p_HP"]])[0])
    assert again == ref
    for s in (a, b):
        s.terminate()
        s.freeInstance()
