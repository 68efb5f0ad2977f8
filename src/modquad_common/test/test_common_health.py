"""Health has one definition, and it is the one of the message: the constants of
ModuleStateArray.msg, read from the interface file and from the generated message class.
"""

from pathlib import Path
import re

import pytest

from modquad_common.health import Health

MSG_FILE = Path(__file__).resolve().parents[2] / "modquad_msgs" / "msg" / "ModuleStateArray.msg"


def msg_constants() -> dict[str, int]:
    """``{NAME: value}`` of the ``uint8 NAME=value`` lines of ModuleStateArray.msg."""
    pattern = re.compile(r"^\s*uint8\s+([A-Z_]+)\s*=\s*(\d+)\s*(#.*)?$")
    found = {}
    for line in MSG_FILE.read_text().splitlines():
        match = pattern.match(line)
        if match:
            found[match.group(1)] = int(match.group(2))
    return found


def test_health_equals_the_constants_of_the_interface_file():
    assert msg_constants() == {code.name: code.value for code in Health}
    assert [code.value for code in Health] == [0, 1, 2, 3]


def test_health_equals_the_constants_of_the_generated_message():
    msg = pytest.importorskip("modquad_msgs.msg")
    for code in Health:
        assert getattr(msg.ModuleStateArray, code.name) == code.value, code.name
