"""pytest configuration of the modquad_ctrl tests."""


def pytest_configure(config):
    # Registered here so the marker is known wherever these tests run (run_tests.sh, colcon).
    config.addinivalue_line("markers", "slow: a test that takes minutes (the quick reproduce run)")
