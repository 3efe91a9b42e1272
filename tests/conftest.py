import pytest

import hybrid_collision as hc


@pytest.fixture(scope="session")
def solo12():
    return hc.load_robot("solo12")


@pytest.fixture(scope="session")
def solo12_config():
    return hc.load_config("solo12")
