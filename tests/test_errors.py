"""errors: one base class, messages that name the problem, context added one way."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_planner import errors
from grasp_planner.errors import (
    GraspPlannerError,
    InputError,
    ResourceError,
    SingularGraspError,
    SolverError,
    UnknownNameError,
    check_choice,
    check_shape,
    quote,
    with_context,
)


def test_one_base_class():
    for cls in (InputError, UnknownNameError, ResourceError, SingularGraspError, SolverError):
        assert issubclass(cls, GraspPlannerError)
    assert issubclass(InputError, ValueError) and issubclass(UnknownNameError, KeyError)
    assert not hasattr(errors, "InfeasibleError")  # removed: nothing raised it


def test_unknown_name_suggests_close_names_or_lists_known_ones():
    err = UnknownNameError("frame", "link_3_tip", ["link_3.0_tip", "link_7.0_tip", "base"])
    assert str(err) == "unknown frame 'link_3_tip'; did you mean 'link_3.0_tip', 'link_7.0_tip'?"
    assert (err.kind, err.name) == ("frame", "link_3_tip") and len(err.known) == 3
    far = UnknownNameError("robot", "zz", [f"r{i}" for i in range(15)])
    assert str(far).startswith("unknown robot 'zz'; known: 'r0', 'r1'") and str(far).endswith(
        ", ...")


def test_check_choice_and_check_shape():
    check_choice("model", "linear", ("linear", "box"))
    with pytest.raises(UnknownNameError, match="unknown model 'liner'; did you mean 'linear'"):
        check_choice("model", "liner", ("linear", "box"))
    check_shape("J", np.zeros((4, 7)), (4, None))
    with pytest.raises(InputError, match=r"^J: expected shape \(4, \*\), got \(3, 7\)$"):
        check_shape("J", np.zeros((3, 7)), (4, None))
    with pytest.raises(InputError, match=r"^w: expected shape \(6,\), got \(6, 1\)$"):
        check_shape("w", np.zeros((6, 1)), (6,))
    with pytest.raises(InputError, match=r"expected shape \(3,\), got None"):
        check_shape("p", [1.0, 2.0, 3.0], (3,))  # a list has no shape: convert first


def test_with_context_prefixes_and_keeps_the_error():
    err = UnknownNameError("joint", "j9", ["j1", "j2"])
    out = with_context("hand.yaml: stiffness.joint: ", err)
    assert out is err and isinstance(out, UnknownNameError) and out.known == ["j1", "j2"]
    assert str(out).startswith("hand.yaml: stiffness.joint: unknown joint 'j9'")
    assert str(with_context("f: ", InputError())) == "f: "


def test_quote_is_short_and_printable():
    assert quote("a\x1b[31mb\n") == "'a\\x1b[31mb\\n'"
    long = quote("x" * 500)
    assert len(long) <= errors.QUOTE_LIMIT and "..." in long  # reprlib elides the middle
    nested: list = []
    nested.append(nested)
    assert len(quote(nested)) <= errors.QUOTE_LIMIT  # self-reference: bounded, no recursion


def test_number_validators_say_what_is_wanted_in_one_line():
    from grasp_planner.errors import check_array, check_int, check_real

    assert check_int("n", 3) == 3 and check_int("n", 2.0) == 2 and check_int("n", np.int64(4)) == 4
    assert type(check_int("n", np.int64(4))) is int
    for bad, message in ((1.5, r"^n: must be a whole number \(got 1.5\)$"),
                         (True, r"^n: must be a whole number \(got True\)$"),
                         ("3", r"^n: must be a whole number \(got '3'\)$"),
                         (float("inf"), r"^n: must be a whole number \(got inf\)$"),
                         (0, r"^n: must be in \[1, 8\] \(got 0\)$")):
        with pytest.raises(InputError, match=message):
            check_int("n", bad, 1, 8)
    assert check_real("x", np.float32(0.5), 0, lo_open=True) == 0.5
    assert check_real("x", float("inf"), 0, finite=False) == float("inf")
    for bad, message in (("a", r"^x: must be a finite number > 0 \(got 'a'\)$"),
                         (None, r"^x: must be a finite number > 0 \(got None\)$"),
                         (float("nan"), r"^x: must be a finite number > 0 \(got nan\)$"),
                         (float("inf"), r"^x: must be a finite number > 0 \(got inf\)$"),
                         (-0.3, r"^x: must be > 0 \(got -0.3\)$")):
        with pytest.raises(InputError, match=message):
            check_real("x", bad, 0, lo_open=True)
    with pytest.raises(InputError, match=r"^t: must be in \(0, 1\) \(got 1.0\)$"):
        check_real("t", 1.0, 0, 1, lo_open=True, hi_open=True)
    f = np.zeros(4)
    assert check_array("f", f, (4,)) is f  # no copy of a float array
    for bad, shape, message in (
            ("abc", None, r"^f: must be an array of numbers \(got 'abc'\)$"),
            ([1.0, "x"], None, r"^f: must be an array of numbers"),
            ([[0.0, 1.0], [np.nan, 0.0]], None, r"^f\[1, 0\]: must be finite \(got nan\)$"),
            ([1.0, 2.0], (4,), r"^f: expected shape \(4,\), got \(2,\)$")):
        with pytest.raises(InputError, match=message):
            check_array("f", bad, shape)


def test_counts_are_refused_against_the_memory_before_allocating():
    from grasp_planner.errors import check_count, make_rng

    assert check_count("n", 1000, 8, memory=2**20) == 1000
    with pytest.raises(ResourceError, match=r"^n: 100000 rows need about 0.000745 GiB; at most "
                                            r"65536 fit in the memory available here$"):
        check_count("n", 10**5, 8, what="rows", memory=2**20)
    with pytest.raises(ResourceError, match=r"^n: at most 10 items \(got 11\)$"):
        check_count("n", 11, 8, limit=10)  # the limit binds, not the memory
    rng = np.random.default_rng(1)
    assert make_rng("seed", rng) is rng
    assert make_rng("seed", 7).random() == np.random.default_rng(7).random()
    for bad, message in ((1.5, "whole number"), (-1, r">= 0 \(got -1\)"), ("7", "whole number")):
        with pytest.raises(InputError, match=rf"^seed: must be (a )?{message}"):
            make_rng("seed", bad)


def test_a_name_that_is_not_a_string_is_an_unknown_name():
    for value in (None, ["linear"], 3):
        with pytest.raises(UnknownNameError, match=r"^unknown model .*; known: 'linear', 'box'$"):
            check_choice("model", value, {"linear": 1, "box": 2})
