"""Lift Fast DDS's cap on a reader's history, so the recorder's ``queue_depth`` is what it says.

Fast DDS bounds every DataReader's history by its resource limits as well as by its KEEP_LAST
depth, and rmw_fastrtps passes only the depth: with the built-in limits (``max_samples`` 5000)
a subscription of depth 10,000 holds 5,000 messages and refuses the rest of a burst until the
recorder takes from it; a reliable publisher keeps the refused ones only as far as its own depth
reaches (10 on the flight nodes), so they are lost (measured: 5,000 of 20,000 messages
published while the reader was not taken from, at depth 10,000 and 100,000 alike;
``tests/test_recorder_queue.py``). Fast DDS takes its default reader QoS from the
XML profiles file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2.x, Jazzy's; 3.x
reads ``FASTDDS_DEFAULT_PROFILES_FILE``) when the process creates its first participant, so
:func:`lift_reader_history_cap` writes a profile whose default data reader allows
``max_samples`` and sets that variable for this process, before ``rclpy.init``. The depth
then bounds each subscription, and memory grows only with what is queued (Fast DDS starts
each history at its ``allocated_samples`` and grows it on demand).

Nothing is changed when the process does not run Fast DDS (``RMW_IMPLEMENTATION`` names
another rmw), or the user gives profiles of their own (either variable set, or
``SKIP_DEFAULT_XML``): their limits apply then. No rclpy here.
"""

from __future__ import annotations

from collections.abc import MutableMapping
import os
from pathlib import Path
import tempfile

#: The environment variable Jazzy's Fast DDS (2.x) reads its XML profiles file from.
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: Variables that mean the user gives profiles of their own (2.x, 3.x, none at all).
USER_PROFILE_VARIABLES = (PROFILES_VARIABLE, "FASTDDS_DEFAULT_PROFILES_FILE", "SKIP_DEFAULT_XML")
#: rmw implementations backed by Fast DDS ("": RMW_IMPLEMENTATION unset, Jazzy's default).
FASTDDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
#: Fast DDS's own reader history cap (``ResourceLimitsQosPolicy.max_samples``), messages.
FASTDDS_DEFAULT_MAX_SAMPLES = 5000

_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<!-- written by modquad_sim.reader_limits: a reader's history bounded by its depth alone -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="modquad_recorder_reader" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>{max_samples}</max_samples>
          <max_samples_per_instance>{max_samples}</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
    </data_reader>
  </profiles>
</dds>
"""


def reader_profile_xml(max_samples: int) -> str:
    """A Fast DDS profiles document whose default data reader holds up to ``max_samples``."""
    if max_samples < 1:
        raise ValueError(f"max_samples must be >= 1, got {max_samples}")
    return _PROFILE.format(max_samples=int(max_samples))


def runs_fastdds(environ: MutableMapping[str, str]) -> bool:
    """True when the process's rmw (RMW_IMPLEMENTATION, unset = Jazzy's default) is Fast DDS."""
    return environ.get("RMW_IMPLEMENTATION", "").strip() in FASTDDS_RMWS


def lift_reader_history_cap(
    max_samples: int, environ: MutableMapping[str, str] | None = None
) -> Path | None:
    """Make ``max_samples`` the cap of every reader of this process (call before ``rclpy.init``).

    Returns the profiles file written (the caller removes it once the node exists), or None
    when nothing was changed: not Fast DDS, or profiles of the user's own in the environment.
    """
    environ = os.environ if environ is None else environ
    if not runs_fastdds(environ) or any(v in environ for v in USER_PROFILE_VARIABLES):
        return None
    descriptor, name = tempfile.mkstemp(prefix="modquad_recorder_", suffix=".xml")
    with os.fdopen(descriptor, "w", encoding="utf-8") as stream:
        stream.write(reader_profile_xml(max_samples))
    environ[PROFILES_VARIABLE] = name
    return Path(name)


__all__ = [
    "FASTDDS_DEFAULT_MAX_SAMPLES",
    "FASTDDS_RMWS",
    "PROFILES_VARIABLE",
    "USER_PROFILE_VARIABLES",
    "lift_reader_history_cap",
    "reader_profile_xml",
    "runs_fastdds",
]
