import swarm_bus


def test_package_imports():
    assert swarm_bus.SCHEMA_VERSION == 2
