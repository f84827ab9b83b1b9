import pathlib
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
FMU = ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu"

# A test that hangs fails with its traceback after this many seconds and the others run on
# (pytest-timeout); without it one hang used up the whole CI budget. The slowest test takes
# about 10 s on 2 cores (pytest --durations=10), so this only catches hangs.
PER_TEST_SECONDS = 600


def pytest_collection_modifyitems(items):
    for item in items:
        if item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(PER_TEST_SECONDS))


@pytest.fixture(scope="session")
def fmu_path():
    assert FMU.exists(), f"{FMU} is missing: run `cargo xtask fmu` first"
    return str(FMU)
