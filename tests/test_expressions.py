"""parsph/expressions.py: text arithmetic evaluated without eval, on numbers and arrays; what it
refuses, it refuses with the reason."""
import numpy as np
import pytest

from parsph.expressions import ExpressionError, compile_expression


def test_an_expression_evaluates_elementwise_with_constants_and_functions():
    e = compile_expression("U*sin(2*pi*x/L) + max(y, 0)", names=("x", "y", "U", "L"))
    x = np.array([0.0, 0.25, 0.5])
    assert np.allclose(e(x=x, y=np.array([-1.0, 1.0, 2.0]), U=0.5, L=1.0), 0.5 * np.sin(2 * np.pi * x) + [0, 1, 2])
    assert sorted(e.names) == ["L", "U", "x", "y"]
    assert compile_expression("1/0")() == np.inf and compile_expression("9**9**9")() == np.inf   # numpy's, no hang


@pytest.mark.parametrize("text,why", [
    ("__import__('os')", "unknown function"), ("x.real", "not allowed"), ("x[0]", "not allowed"),
    ("lambda: 1", "not allowed"), ("'a'", "not allowed"), ("sin(x, x)", "takes 1 argument"),
    ("open('f')", "unknown function"), ("z + 1", "unknown name 'z'"), ("1 +", "does not parse"), ("", "non-empty"),
    ("f(x=1)", "not allowed"), ("True", "not allowed")])
def test_what_is_not_arithmetic_is_refused_with_the_reason(text, why):
    with pytest.raises(ExpressionError, match=why):
        compile_expression(text, names=("x",))


def test_a_missing_value_is_named():
    with pytest.raises(ExpressionError, match="no value for x"):
        compile_expression("x + 1", names=("x",))()
