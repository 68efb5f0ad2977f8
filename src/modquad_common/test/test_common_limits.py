"""modquad_common.limits on known answers: the documented ranges, booleans refused by every
numeric check, and the bounded quoting of user values at each of its cut-offs (issue 20).

The other tests of the ranges (src/modquad_opt/test/test_input_limits.py) name the limits by their
constants, so a changed constant moves the test with it; these pin the numbers the README's
"Input limits" table promises.
"""

from __future__ import annotations

import math
import re

import pytest

from modquad_common import limits
from modquad_common.errors import InvalidModuleError, ModquadError
from modquad_common.inventory import make_module
from modquad_common.limits import quote, RangeError

GOOD = {"mass": 2.0, "inertia": [0.05, 0.05, 0.03], "max_thrust": 60.0}

#: (check, low, high) of every numeric check, with the README's numbers.
CHECKS = [
    (limits.check_mass, 1e-3, 1e3),
    (limits.check_inertia, 1e-9, 1e4),
    (limits.check_max_thrust, 1e-3, 1e5),
    (limits.check_module_size, 0.01, 10.0),
    (limits.check_lambda, 0.0, 1e6),
    (limits.check_time_limit, 0.0, 86400.0),
]


def test_the_ranges_are_the_documented_ones():
    """Catches a changed range constant (e.g. ``MAX_MODULE_SIZE = 11.0``, ``MAX_LAMBDA =
    1000001.0``, ``MAX_TIME_LIMIT = 86401.0``, ``MAX_MODULE_ID_LENGTH = 65``,
    ``MAX_QUOTED_CHARS = 61``): each is the README's number.
    """
    documented = {
        "MIN_MODULE_MASS": 1e-3,
        "MAX_MODULE_MASS": 1e3,
        "MIN_MODULE_INERTIA": 1e-9,
        "MAX_MODULE_INERTIA": 1e4,
        "MIN_MAX_THRUST": 1e-3,
        "MAX_MAX_THRUST": 1e5,
        "MIN_MODULE_SIZE": 0.01,
        "MAX_MODULE_SIZE": 10.0,
        "MAX_LAMBDA": 1e6,
        "MAX_TIME_LIMIT": 86400.0,
        "MAX_MODULE_ID_LENGTH": 64,
        "MAX_QUOTED_CHARS": 60,
    }
    assert {name: getattr(limits, name) for name in documented} == documented


@pytest.mark.parametrize("check, low, high", CHECKS)
def test_each_check_holds_its_ends_and_refuses_just_outside(check, low, high):
    """Catches a flipped or shifted bound in ``check_range`` (``<`` for ``<=``, a range
    constant moved outward): the ends pass, a relative 1e-9 beyond them is refused with the
    range in the message.
    """
    assert check(high, "x") == high
    assert check(int(high) if high == int(high) else high, "x") == high  # an int is a number
    with pytest.raises(RangeError, match=re.escape(f"x must be in [{low:g}, {high:g}]")):
        check(high * (1 + 1e-9), "x")
    if low > 0:
        assert check(low, "x") == low
        with pytest.raises(RangeError, match="x must be in"):
            check(low * (1 - 1e-9), "x")
    else:
        assert check(0.0, "x") == 0.0
        with pytest.raises(RangeError, match="x must be in"):
            check(-1e-300, "x")


@pytest.mark.parametrize("check, low, high", CHECKS)
@pytest.mark.parametrize("flag", [False, True])
def test_booleans_are_refused_by_every_numeric_check(check, low, high, flag):
    """Catches a check that takes a bool for a number (``max_thrust=False`` accepted as a 0 N
    passive module, ``time_limit=False`` as "no limit", ``lambda1=True`` as 1): float(True)
    is 1.0 and ``False == 0``, so only an explicit refusal stops them.
    """
    with pytest.raises(RangeError, match="x must be a number, got " + str(flag)):
        check(flag, "x")


@pytest.mark.parametrize("field", ["mass", "max_thrust", "inertia0", "inertia1", "inertia2"])
@pytest.mark.parametrize("flag", [False, True])
def test_a_module_with_a_boolean_quantity_is_refused(field, flag):
    """Catches the inventory entry (``make_module``) accepting a bool in any numeric field, e.g.
    ``max_thrust: false`` read from YAML as a passive module.
    """
    entry = {**GOOD, "inertia": list(GOOD["inertia"])}
    if field.startswith("inertia"):
        entry["inertia"][int(field[-1])] = flag
    else:
        entry[field] = flag
    with pytest.raises(InvalidModuleError, match="must be a number, got " + str(flag)):
        make_module("a", **entry)


def test_zero_max_thrust_is_the_only_value_below_the_range_taken():
    """Catches the passive-module exception widened (any value below MIN_MAX_THRUST taken, or a
    negative zero refused): exactly 0 / 0.0 / -0.0 give 0.0, a bool and 1e-300 do not.
    """
    for zero in (0, 0.0, -0.0):
        assert limits.check_max_thrust(zero, "t") == 0.0
    for value in (1e-300, -1e-300, False):
        with pytest.raises(RangeError, match="t must be"):
            limits.check_max_thrust(value, "t")


def test_non_numbers_and_non_finite_values_get_their_own_reason():
    """Catches the reasons mixed up (a string reported as "not finite", nan let through as a
    number: ``not math.isfinite`` dropped) and the error class argument ignored.
    """
    with pytest.raises(RangeError, match="x must be a number, got '2'"):
        limits.as_number("2", "x")
    with pytest.raises(RangeError, match="x must be a number, got b'2'"):
        limits.as_number(b"2", "x")
    with pytest.raises(RangeError, match="x must be a finite number, got None"):
        limits.as_number(None, "x")
    with pytest.raises(RangeError, match="x must be a finite number, got <an integer of"):
        limits.as_number(10**400, "x")  # float() overflows
    for value in (math.nan, math.inf, -math.inf):
        with pytest.raises(RangeError, match=f"x must be finite, got {value}"):
            limits.as_number(value, "x")

    class Custom(ModquadError):
        pass

    with pytest.raises(Custom, match="y must be in"):
        limits.check_mass(0.0, "y", Custom)
    with pytest.raises(Custom, match="y must be a number"):
        limits.check_lambda(True, "y", Custom)
    assert limits.as_number(3, "x") == 3.0 and isinstance(limits.as_number(3, "x"), float)


def test_the_unit_is_named_only_when_there_is_one():
    """Catches the unit suffix lost or always added: "... kg, got ..." for a mass, no unit for
    a dimensionless lambda.
    """
    with pytest.raises(RangeError, match=r"^m must be in \[0.001, 1000\] kg, got 0$"):
        limits.check_mass(0, "m")
    with pytest.raises(RangeError, match=r"^l must be in \[0, 1e\+06\], got -1$"):
        limits.check_lambda(-1, "l")
    with pytest.raises(RangeError, match=r"^time_limit must be in \[0, 86400\] s \(0 = none\)"):
        limits.check_time_limit(-1)
    with pytest.raises(RangeError, match=r"^module_size must be in \[0.01, 10\] m, got 20$"):
        limits.check_module_size(20)


def test_quote_cuts_integers_at_129_bits():
    """Catches the integer cut-off moved (``> 128`` as ``>= 128`` or ``> 129``) or a bool
    described as an integer: 2^128 - 1 (128 bits) is quoted in full, 2^128 by its size.
    """
    assert quote(2**128 - 1) == "340282366920938463463374607431768211455"
    assert quote(2**128) == "<an integer of 129 bits>"
    assert quote(-(2**200)) == "<an integer of 201 bits>"
    assert quote(True) == "True"


def test_quote_cuts_bytes_above_the_quoted_length():
    """Catches the bytes cut-off moved (``>`` as ``>=``): 60 bytes are quoted (cut to 60
    characters by the repr), 61 by their count; a bytearray too.
    """
    quoted = quote(b"x" * 60)
    assert len(quoted) == 60 and quoted.startswith("b'x") and "..." in quoted
    assert quote(b"x" * 61) == "<61 bytes>"
    assert quote(bytearray(100)) == "<100 bytes>"
    assert quote(b"ab") == "b'ab'"


def test_quote_cuts_strings_containers_and_depth():
    """Catches the repr limits changed (string length, 4 items per container, depth 2):
    known answers of each.
    """
    text = quote("x" * 100)
    assert len(text) == 60 and text == "'" + "x" * 27 + "..." + "x" * 28 + "'"
    assert quote("x" * 58) == "'" + "x" * 58 + "'"
    assert quote(list(range(10))) == "[0, 1, 2, 3, ...]"
    assert quote(tuple(range(5))) == "(0, 1, 2, 3, ...)"
    assert quote(set(range(5))) == "{0, 1, 2, 3, ...}"
    assert quote(frozenset(range(5))) == "frozenset({0, 1, 2, 3, ...})"
    assert quote({k: k for k in range(5)}) == "{0: 0, 1: 1, 2: 2, 3: 3, ...}"
    assert quote([1, 2, 3, 4]) == "[1, 2, 3, 4]"
    assert quote([[[1]]]) == "[[[...]]]"
    assert quote([[1]]) == "[[1]]"


def test_quote_never_exceeds_four_times_the_quoted_length():
    """Catches the overall cap changed (``<=`` as ``<``, ``4 *`` as ``5 *``, the ``"..."``
    dropped): a 240-character quote is whole, a 241-character one is cut to 240 + "...".
    """
    whole = ["a" * 56] * 4  # repr: 4 * 58 + 3 * 2 + 2 = 240 characters
    assert quote(whole) == repr(whole) and len(repr(whole)) == 240
    longer = ["a" * 56] * 3 + ["a" * 57]
    assert len(repr(longer)) == 241
    assert quote(longer) == repr(longer)[:240] + "..."


def _length_fails(self: object) -> int:
    raise RuntimeError("no length")


def test_quote_of_a_failing_repr_names_the_type():
    """Catches the failing-repr guard removed: a refusal must not become a traceback; reprlib
    itself guards ``__repr__``, what reaches the guard is a container reprlib takes apart by
    its type name, here one whose length fails.
    """
    # reprlib dispatches on the type's name: a type named dict whose length fails
    failing_dict = type("dict", (), {"__len__": _length_fails})
    assert quote(failing_dict()) == "<a dict>"
