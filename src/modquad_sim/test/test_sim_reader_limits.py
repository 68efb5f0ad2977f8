"""reader_limits: when the recorder lifts Fast DDS's reader cap, and the profile it writes."""

from xml.etree import ElementTree

import pytest

from modquad_sim.reader_limits import (
    lift_reader_history_cap,
    PROFILES_VARIABLE,
    reader_profile_xml,
    runs_fastdds,
    USER_PROFILE_VARIABLES,
)

NS = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def limits_of(document: str) -> dict[str, int]:
    root = ElementTree.fromstring(document)
    reader = root.find("dds:profiles/dds:data_reader", NS)
    assert reader is not None and reader.get("is_default_profile") == "true"
    limits = reader.find("dds:topic/dds:resourceLimitsQos", NS)
    assert limits is not None
    return {child.tag.split("}")[1]: int(child.text or "") for child in limits}


def test_the_profile_lets_every_reader_hold_max_samples():
    assert limits_of(reader_profile_xml(123_456)) == {
        "max_samples": 123_456,
        "max_samples_per_instance": 123_456,
    }
    with pytest.raises(ValueError, match="max_samples"):
        reader_profile_xml(0)


@pytest.mark.parametrize("rmw", [None, "rmw_fastrtps_cpp", " rmw_fastrtps_dynamic_cpp "])
def test_fast_dds_gets_the_profile_written_and_named_in_the_environment(rmw):
    environ = {} if rmw is None else {"RMW_IMPLEMENTATION": rmw}
    assert runs_fastdds(environ)
    path = lift_reader_history_cap(50_000, environ)
    try:
        assert path is not None and environ[PROFILES_VARIABLE] == str(path)
        assert limits_of(path.read_text())["max_samples"] == 50_000
    finally:
        if path is not None:
            path.unlink()


@pytest.mark.parametrize("variable", USER_PROFILE_VARIABLES)
def test_profiles_of_the_users_own_are_left_alone(variable):
    environ = {variable: "/somewhere/profiles.xml"}
    assert lift_reader_history_cap(50_000, environ) is None
    assert environ == {variable: "/somewhere/profiles.xml"}


def test_another_rmw_is_left_alone():
    environ = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert not runs_fastdds(environ)
    assert lift_reader_history_cap(50_000, environ) is None
    assert PROFILES_VARIABLE not in environ
