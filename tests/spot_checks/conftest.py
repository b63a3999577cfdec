import pytest


def pytest_collection_modifyitems(items):
    """Every spot check reruns whole drives: slow (``make test-fast`` leaves them out, ``make test`` runs them)."""
    for item in items:
        if item.get_closest_marker("spot_check") is not None:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _data(request):
    if request.node.get_closest_marker("spot_check") is not None:
        from .spot import require_data

        require_data()
