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
