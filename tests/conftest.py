import pytest

import hybrid_collision as hc


@pytest.fixture(scope="session")
def solo12():
    return hc.load_robot("solo12")


@pytest.fixture(scope="session")
def solo12_paper_config():
    return hc.load_config("solo12_paper")


@pytest.fixture(scope="session", autouse=True)
def kernel_cache(tmp_path_factory):
    """Compiled model kernels of the suite go to a folder of its own, not the user's cache."""
    import os

    from hybrid_collision.codegen.kernel_cache import CACHE_ENV

    folder = tmp_path_factory.mktemp("kernel-cache")
    before = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(folder)
    yield folder
    if before is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = before
