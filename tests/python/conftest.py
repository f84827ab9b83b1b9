import pathlib
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
FMU = ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu"


@pytest.fixture(scope="session")
def fmu_path():
    assert FMU.exists(), f"{FMU} is missing: run `cargo xtask fmu` first"
    return str(FMU)
