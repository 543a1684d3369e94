import math
import re

import pytest

from hydrocyl.models import parameters


def test_table_has_the_interface_of_the_fmu():
    assert parameters.output_names() == ("y", "v", "a", "jerk", "p_A", "p_B", "F_f", "z")
    assert parameters.input_names() == ("U", "F_d")
    defaults = parameters.default_parameters()
    # seed values stated in the paper
    assert defaults["E_oil"] == 18e6
    assert (defaults["sigma_0"], defaults["sigma_1"]) == (2500.0, 500.0)
    assert (defaults["F_C"], defaults["F_S"], defaults["F_v"], defaults["v_s"]) == (120.0, 180.0, 175.0, 0.019)


def test_default_initial_state_is_static_without_disturbance():
    d = parameters.default_parameters()
    net_force = (d["p_A_start"] - d["p_B_start"] / d["phi"]) * d["A_A"]
    assert math.isclose(net_force, 0.0, abs_tol=1e-9)


@pytest.mark.parametrize("name, value, message", [
    ("m", 0.0, "m = 0.0 must be positive"),
    ("sigma_1", -1.0, "sigma_1 = -1.0 must not be negative"),
    ("y_start", math.nan, "y_start = nan is not finite"),
    ("no_such", 1.0, "unknown plant parameter 'no_such'"),
    ("p_r", 3e7, "p_0 = 20000000.0 must exceed p_r = 30000000.0"),
    ("friction_model", 0.5, "friction_model must be 0 (LuGre), 1 (Stribeck) or 2 (Karnopp), "
                            "not 0.5"),
    ("friction_model", "Coulomb", "friction_model must be one of LuGre, Stribeck, Karnopp"),
])
def test_bad_parameters_are_named(name, value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        parameters.check_parameters({name: value})


def test_state_scales_are_the_nominal_magnitudes_of_the_states():
    d = parameters.default_parameters()
    assert parameters.state_names() == ("y", "v", "p_A", "p_B", "z")
    assert parameters.state_scales() == {"y": d["H"], "v": 1.0, "p_A": d["p_0"], "p_B": d["p_0"],
                                         "z": (d["F_C"] + d["F_S"]) / d["sigma_0"]}
    stiff = parameters.state_scales({"sigma_0": 1e6, "H": 0.2})
    assert (stiff["z"], stiff["y"]) == ((d["F_C"] + d["F_S"]) / 1e6, 0.2)


def test_a_state_scale_is_an_arithmetic_expression_of_parameters_only():
    import ast
    with pytest.raises(ValueError, match="only parameter names, numbers"):
        parameters.PLANT._evaluate(ast.parse("__import__('os')", mode="eval"), {},
                                   "__import__('os')")
    with pytest.raises(ValueError, match="only parameter names, numbers"):
        parameters.PLANT._evaluate(ast.parse("no_such * 2", mode="eval"), {}, "no_such * 2")
