import pytest


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", help="also run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        for item in items:
            item.add_marker(pytest.mark.slow)  # keeps them selected by '-m slow' style filters
