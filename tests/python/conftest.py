import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "example-systems"))


@pytest.fixture(scope="session")
def fmu():
    path = Path(os.environ.get("PISTONGAP_FMU", ROOT / "out" / "PistonGap.fmu"))
    if not path.exists():
        pytest.fail(f"{path} not found: run ./build-fmu first")
    return str(path)


@pytest.fixture(scope="session")
def fmu3():
    path = Path(os.environ.get("PISTONGAP_FMU3", ROOT / "out" / "PistonGap-fmi3.fmu"))
    if not path.exists():
        pytest.fail(f"{path} not found: run ./build-fmu first")
    return str(path)


@pytest.fixture(scope="session")
def circuit_fmu(fmu):
    """The pump circuit's FMU, built beside PistonGap.fmu."""
    path = Path(fmu).with_name("PistonGapCircuit.fmu")
    if not path.exists():
        pytest.fail(f"{path} not found: run ./build-fmu first")
    return str(path)
