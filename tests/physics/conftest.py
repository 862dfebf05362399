"""The float64 oracle of the physics tests."""

import pytest

from tests.physics import serpentine_oracle


@pytest.fixture(scope="session")
def oracle():
    return serpentine_oracle
