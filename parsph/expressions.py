"""Arithmetic expressions from text files, evaluated without `eval`.

    compile_expression("U*sin(2*pi*x/L)", names={"x", "U", "L"})(x=xs, U=0.5, L=2.0)

The grammar is Python's for numbers, names, + - * / ** %, unary minus, parentheses and calls
of the functions in FUNCTIONS (numpy's, so arrays evaluate element-wise); `pi` and `e` are
constants. Nothing else parses: no attributes, subscripts, comprehensions, keywords or
strings, so a file cannot reach Python. Errors are ExpressionError with the reason.
"""
import ast
import operator

import numpy as np

FUNCTIONS = {name: getattr(np, name) for name in (
    "sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
    "exp", "log", "log10", "sqrt", "abs", "minimum", "maximum", "floor", "ceil", "sign", "hypot")}
FUNCTIONS |= {"min": np.minimum, "max": np.maximum}
# each function's number of arguments (numpy's ufuncs take an `out` array positionally after
# them, which an expression must never reach)
ARITY = {name: getattr(f, "nin", 1) for name, f in FUNCTIONS.items()}
CONSTANTS = {"pi": float(np.pi), "e": float(np.e)}
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow, ast.Mod: operator.mod}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}


class ExpressionError(ValueError):
    """An expression that does not parse, or names what it may not."""


def _check(node, names):
    if isinstance(node, ast.Expression):
        return _check(node.body, names)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return
    if isinstance(node, ast.Name):
        if node.id not in names and node.id not in CONSTANTS:
            allowed = ", ".join(sorted(set(names) | set(CONSTANTS)))
            raise ExpressionError(f"unknown name '{node.id}' (allowed: {allowed}, and the functions "
                                  f"{', '.join(sorted(FUNCTIONS))})")
        return
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        _check(node.left, names)
        return _check(node.right, names)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _check(node.operand, names)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        if node.func.id not in FUNCTIONS:
            raise ExpressionError(f"unknown function '{node.func.id}' (allowed: {', '.join(sorted(FUNCTIONS))})")
        if len(node.args) != ARITY[node.func.id]:
            raise ExpressionError(f"'{ast.unparse(node)}': {node.func.id} takes {ARITY[node.func.id]} argument(s)")
        for a in node.args:
            _check(a, names)
        return
    raise ExpressionError(f"'{ast.unparse(node)}' is not allowed: only numbers, names, + - * / ** %, "
                          "parentheses and function calls")


def _eval(node, env):
    if isinstance(node, ast.Constant):
        return np.float64(node.value)          # floats: no arbitrary-precision integer powers
    if isinstance(node, ast.Name):
        return env[node.id] if node.id in env else CONSTANTS[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_eval(node.left, env), _eval(node.right, env))
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_eval(node.operand, env))
    return FUNCTIONS[node.func.id](*(_eval(a, env) for a in node.args))


class Expression:
    """A checked expression; call it with a value for each of its names."""

    def __init__(self, text, names):
        if not isinstance(text, str) or not text.strip():
            raise ExpressionError("an expression must be a non-empty string")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as e:
            raise ExpressionError(f"'{text}' does not parse: {e.msg}") from None
        _check(tree, set(names))
        self.text, self._body = text, tree.body
        self.names = sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - set(CONSTANTS)
                            - {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call)})

    def __call__(self, **values):
        """The value (a float or an array, numpy's broadcasting) for these names' values; a
        division by zero or an overflow gives inf or nan as numpy does, not an exception."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ExpressionError(f"'{self.text}': no value for {', '.join(missing)}")
        with np.errstate(all="ignore"):
            try:
                return _eval(self._body, {k: (np.float64(v) if isinstance(v, (int, float)) else v)
                                          for k, v in values.items()})
            except (ArithmeticError, ValueError, TypeError) as exc:
                raise ExpressionError(f"'{self.text}' cannot be evaluated: {exc}") from None

    def __repr__(self):
        return f"Expression({self.text!r})"


def compile_expression(text, names=()):
    """An Expression of `text` that may use `names` (and pi, e, FUNCTIONS)."""
    return Expression(text, names)
