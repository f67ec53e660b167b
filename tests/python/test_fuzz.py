"""Fuzzing the FMU from outside (fmpy, FMI 2.0), each group of cases in a subprocess of its
own so that a crash shows as the subprocess's death: bad values for every variable, bad
files for the String parameters, mutated and truncated FMU states, and misused handles. Every
case must end in a clean Error or an acceptable result (finite outputs); none may crash, hang
or return garbage. Seeded: the same cases every run."""

import json
import subprocess
import sys

import pytest
from fmpy import extract, read_model_description

CASES = r"""
import json, math, os, random, sys, tempfile
import ctypes
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi1 import FMICallException

unzipdir, group, seed, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
md = read_model_description(unzipdir)
rng = random.Random(seed)
variables = md.modelVariables
outputs = [v.valueReference for v in variables if v.causality == "output" and v.type == "Real"]
STRINGS = [v for v in variables if v.type == "String"]
BAD = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 0.0, -1.0, 1e-320, 5e9, -5e9]
INTS = [-2**31, -1, 0, 1, 2, 3, 4, 7, 2**31 - 1, 100000]

def instance(name="fuzz"):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    grid = [v.valueReference for v in variables if v.name in ("n_circ", "n_axial")]
    if grid:
        s.setInteger(grid, [12, 6])
    return s

def status(f, *a):
    try:
        f(*a)
        return "ok"
    except FMICallException:
        return "error"
    except Exception as e:  # fmpy raises its own exception types for Error and Fatal
        return "error" if "fmi2" in repr(e) or "status" in repr(e).lower() else "exception: " + repr(e)

def finite_outputs(s):
    try:
        vals = s.getReal(outputs)
    except Exception:
        return True  # refused in this phase: nothing returned
    return all(math.isfinite(v) for v in vals)

def report(case, outcome, s=None):
    good = outcome in ("ok", "error")
    garbage = s is not None and outcome == "ok" and not finite_outputs(s)
    print(json.dumps({"case": case, "outcome": outcome, "garbage": garbage, "good": good and not garbage}), flush=True)

def run_values():
    for k in range(n):
        s = instance()
        v = rng.choice([v for v in variables if v.causality in ("parameter", "input") and v.type != "String"])
        when = rng.choice(["instantiated", "initialized"])
        if when == "initialized":
            s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
        if v.type == "Real":
            x = rng.choice(BAD + [rng.uniform(-1e6, 1e6)])
            out = status(s.setReal, [v.valueReference], [x])
        elif v.type in ("Integer", "Enumeration"):
            x = rng.choice(INTS)
            out = status(s.setInteger, [v.valueReference], [x])
        else:
            x = rng.choice([True, False])
            out = status(s.setBoolean, [v.valueReference], [x])
        if when == "instantiated":
            s.setupExperiment(startTime=0.0)
            out = status(s.enterInitializationMode) if out == "ok" else out
            if out == "ok":
                out = status(s.exitInitializationMode)
        if out == "ok":
            out = status(s.doStep, 0.0, 1e-4)
        report(f"{v.name} = {x!r} ({when})", out, s)
        try:
            s.terminate()
        except Exception:
            pass
        s.freeInstance()

def run_files():
    tmp = tempfile.mkdtemp()
    for k in range(n):
        s = instance()
        v = rng.choice(STRINGS)
        path = os.path.join(tmp, f"f{k}.txt")
        kind = rng.choice(["random bytes", "csv-like", "msh-like", "empty", "folder", "missing"])
        if kind == "random bytes":
            open(path, "wb").write(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 4000))))
        elif kind == "csv-like":
            rows = ["z_m,deviation_m" if rng.random() < 0.5 else "p_Pa,T_K,mu_Pa_s,rho_kg_m3"]
            rows += [",".join(str(rng.choice(BAD + [rng.uniform(-1, 1)])) for _ in range(rng.randrange(1, 5))) for _ in range(rng.randrange(0, 50))]
            open(path, "w").write("\n".join(rows))
        elif kind == "msh-like":
            open(path, "w").write("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n" + " ".join(str(rng.randrange(-5, 10**6)) for _ in range(rng.randrange(0, 200))))
        elif kind == "empty":
            open(path, "w").write("")
        elif kind == "folder":
            path = tmp
        else:
            path = os.path.join(tmp, "does-not-exist")
        out = status(s.setString, [v.valueReference], [path])
        if v.name == "bushing_mesh" and out == "ok":
            dv = next(x.valueReference for x in variables if x.name == "deformation")
            bs = next(x.valueReference for x in variables if x.name == "bushing_support")
            s.setBoolean([dv], [True]); s.setInteger([bs], [3])
        if out == "ok":
            s.setupExperiment(startTime=0.0)
            out = status(s.enterInitializationMode)
            if out == "ok":
                out = status(s.exitInitializationMode)
        report(f"{v.name}: {kind}", out, s if out == "ok" else None)
        s.freeInstance()

def run_states():
    s = instance()
    s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
    s.doStep(0.0, 1e-4)
    state = s.getFMUstate()
    good = bytes(s.serializeFMUstate(state))
    s.freeFMUstate(state)
    for k in range(n):
        data = bytearray(good)
        kind = rng.choice(["flip", "truncate", "extend", "zero run", "random"])
        if kind == "flip":
            for _ in range(rng.randrange(1, 8)):
                i = rng.randrange(len(data)); data[i] ^= 1 << rng.randrange(8)
        elif kind == "truncate":
            data = data[:rng.randrange(len(data))]
        elif kind == "extend":
            data += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
        elif kind == "zero run":
            i = rng.randrange(len(data)); data[i:i + rng.randrange(1, 64)] = bytes(min(64, len(data) - i))
        else:
            data = bytearray(rng.randrange(256) for _ in range(len(data)))
        try:
            st = s.deSerializeFMUstate(bytes(data))
        except Exception:
            report(f"state {kind}", "error")
            continue
        out = status(s.setFMUstate, st)
        if out == "ok":
            out = status(s.doStep, 1e-4, 1e-4)
        report(f"state {kind}", out, s if out == "ok" else None)
        s.freeFMUstate(st)
        if out != "ok":
            continue
        # Continue from a good state again.
        st = s.deSerializeFMUstate(good); s.setFMUstate(st); s.freeFMUstate(st)
    s.freeInstance()

def run_handles():
    lib = None
    a, b = instance("a"), instance("b")
    for x in (a, b):
        x.setupExperiment(startTime=0.0); x.enterInitializationMode(); x.exitInitializationMode()
    fmi2 = a.dll
    st = a.getFMUstate()
    a.freeFMUstate(st)
    cases = [
        ("set a freed state", lambda: a.setFMUstate(st)),
        ("free a freed state", lambda: a.freeFMUstate(st)),
        ("serialize a freed state", lambda: a.serializeFMUstate(st)),
        ("set another instance's state", lambda: a.setFMUstate(b.getFMUstate())),
        ("set a made-up state", lambda: a.setFMUstate(ctypes.c_void_p(12345678))),
    ]
    for name, f in cases:
        report(name, status(f))
    c_dead = a.component
    a.freeInstance()
    fmi2.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    fmi2.fmi2FreeInstance(c_dead)
    report("free an instance twice", "ok")
    fmi2.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    fmi2.fmi2DoStep.restype = ctypes.c_int
    code = fmi2.fmi2DoStep(c_dead, 0.0, 1e-4, 1)
    report("step a freed instance", "error" if code == 3 else f"status {code}")
    code = fmi2.fmi2DoStep(ctypes.c_void_p(0xdeadbeef), 0.0, 1e-4, 1)
    report("step a made-up instance", "error" if code == 3 else f"status {code}")
    report("the other instance goes on", status(b.doStep, 0.0, 1e-4), b)
    b.freeInstance()

{"values": run_values, "files": run_files, "states": run_states, "handles": run_handles}[group]()
"""

GROUPS = [("PistonGap", "values", 200), ("PistonGap", "files", 80), ("PistonGap", "states", 150),
          ("PistonGap", "handles", 0),
          # The circuit has no String variables (no files to fuzz).
          ("PistonGapCircuit", "values", 100), ("PistonGapCircuit", "states", 100),
          ("PistonGapCircuit", "handles", 0)]


@pytest.mark.parametrize("model, group, n", GROUPS)
def test_fuzzed_calls_end_in_clean_errors_or_sensible_results(fmu, circuit_fmu, tmp_path, model, group, n):
    unzipdir = extract(circuit_fmu if model == "PistonGapCircuit" else fmu, str(tmp_path / "unzip"))
    try:
        out = subprocess.run([sys.executable, "-c", CASES, unzipdir, group, "20261217", str(n)],
                             capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{group}: the subprocess hung")
    lines = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    bad = [c for c in lines if not c["good"]]
    counts = {
        "cases": len(lines),
        "clean errors": sum(c["outcome"] == "error" for c in lines),
        "results": sum(c["outcome"] == "ok" and not c["garbage"] for c in lines),
        "bad": len(bad),
    }
    print(group, counts)
    assert out.returncode == 0, f"{group}: the subprocess died ({out.returncode}) after {lines[-1:]}\n{out.stderr[-2000:]}"
    assert not bad, bad
    assert len(lines) == (n if n else 9), counts
