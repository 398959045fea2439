import os

import numpy as np
import pytest
from hypothesis import settings

# In CI every hypothesis test draws the same examples on every run, so a failure there fails
# again on rerun; elsewhere the examples vary and the local example database replays failures.
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(autouse=True)
def _raise_on_float_errors():
    """Division by zero, overflow and invalid operations raise in every test (STYLE 6).

    Underflow is left alone: gradual underflow of products of tiny numbers is correctly
    rounded and harmless to every result checked here.
    """
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


def pytest_addoption(parser):
    parser.addoption(
        "--regen-golden",
        action="store_true",
        default=False,
        help="rewrite tests/golden/*.png from the current renderer instead of comparing",
    )
