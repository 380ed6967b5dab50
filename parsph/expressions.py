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


class _Jet:
    """A value with its first and second derivatives along one variable (Taylor arithmetic
    of order 2): what Expression.derivatives evaluates the tree on."""
    __slots__ = ("v", "d", "dd")

    def __init__(self, v, d=0.0, dd=0.0):
        self.v, self.d, self.dd = np.float64(v), np.float64(d), np.float64(dd)

    def chain(self, f, f1, f2):
        """f(u) from f, f' and f'' at u: (f, f' u', f'' u'^2 + f' u'')."""
        return _Jet(f, f1 * self.d, f2 * self.d ** 2 + f1 * self.dd)


def _jet(x):
    return x if isinstance(x, _Jet) else _Jet(x)


def _j_add(a, b):
    return _Jet(a.v + b.v, a.d + b.d, a.dd + b.dd)


def _j_sub(a, b):
    return _Jet(a.v - b.v, a.d - b.d, a.dd - b.dd)


def _j_mul(a, b):
    return _Jet(a.v * b.v, a.d * b.v + a.v * b.d, a.dd * b.v + 2 * a.d * b.d + a.v * b.dd)


def _j_div(a, b):
    q = a.v / b.v
    q1 = (a.d - q * b.d) / b.v
    return _Jet(q, q1, (a.dd - 2 * q1 * b.d - q * b.dd) / b.v)


def _j_pow(a, b):
    if b.d == 0 and b.dd == 0:          # u^n: also for u <= 0 with an integer n
        n = b.v
        return a.chain(a.v ** n, n * a.v ** (n - 1), n * (n - 1) * a.v ** (n - 2))
    return _j_fun("exp", _j_mul(b, _j_fun("log", a)))


def _j_mod(a, b):
    if b.d != 0 or b.dd != 0:
        raise ExpressionError("the derivative of u % v needs a constant v")
    return _Jet(a.v % b.v, a.d, a.dd)


def _j_atan2(y, x):
    r2 = x.v ** 2 + y.v ** 2
    num, num1 = x.v * y.d - y.v * x.d, x.v * y.dd - y.v * x.dd
    r21 = 2 * (x.v * x.d + y.v * y.d)
    return _Jet(np.arctan2(y.v, x.v), num / r2, (num1 * r2 - num * r21) / r2 ** 2)


def _j_pick(first):
    def pick(a, b):
        take_a = first(a.v, b.v)
        return a if take_a else b
    return pick


# f, f' and f'' of u for the one-argument functions
_D = {
    "sin": lambda u: (np.sin(u), np.cos(u), -np.sin(u)),
    "cos": lambda u: (np.cos(u), -np.sin(u), -np.cos(u)),
    "tan": lambda u: (np.tan(u), 1 / np.cos(u) ** 2, 2 * np.tan(u) / np.cos(u) ** 2),
    "arcsin": lambda u: (np.arcsin(u), (1 - u * u) ** -0.5, u * (1 - u * u) ** -1.5),
    "arccos": lambda u: (np.arccos(u), -(1 - u * u) ** -0.5, -u * (1 - u * u) ** -1.5),
    "arctan": lambda u: (np.arctan(u), 1 / (1 + u * u), -2 * u / (1 + u * u) ** 2),
    "sinh": lambda u: (np.sinh(u), np.cosh(u), np.sinh(u)),
    "cosh": lambda u: (np.cosh(u), np.sinh(u), np.cosh(u)),
    "tanh": lambda u: (np.tanh(u), 1 - np.tanh(u) ** 2, -2 * np.tanh(u) * (1 - np.tanh(u) ** 2)),
    "exp": lambda u: (np.exp(u), np.exp(u), np.exp(u)),
    "log": lambda u: (np.log(u), 1 / u, -1 / u ** 2),
    "log10": lambda u: (np.log10(u), 1 / (u * np.log(10)), -1 / (u * u * np.log(10))),
    "sqrt": lambda u: (np.sqrt(u), 0.5 / np.sqrt(u), -0.25 * u ** -1.5),
    "abs": lambda u: (np.abs(u), np.sign(u), 0.0),
    "floor": lambda u: (np.floor(u), 0.0, 0.0),
    "ceil": lambda u: (np.ceil(u), 0.0, 0.0),
    "sign": lambda u: (np.sign(u), 0.0, 0.0),
}
_D2 = {"arctan2": _j_atan2,
       "hypot": lambda a, b: _j_fun("sqrt", _j_add(_j_mul(a, a), _j_mul(b, b))),
       "minimum": _j_pick(lambda a, b: a <= b), "min": _j_pick(lambda a, b: a <= b),
       "maximum": _j_pick(lambda a, b: a >= b), "max": _j_pick(lambda a, b: a >= b)}
_J_BINARY = {ast.Add: _j_add, ast.Sub: _j_sub, ast.Mult: _j_mul, ast.Div: _j_div, ast.Pow: _j_pow,
             ast.Mod: _j_mod}


def _j_fun(name, u):
    return u.chain(*_D[name](u.v))


def _eval_jet(node, env):
    if isinstance(node, ast.Constant):
        return _Jet(node.value)
    if isinstance(node, ast.Name):
        return _jet(env[node.id] if node.id in env else CONSTANTS[node.id])
    if isinstance(node, ast.BinOp):
        return _J_BINARY[type(node.op)](_eval_jet(node.left, env), _eval_jet(node.right, env))
    if isinstance(node, ast.UnaryOp):
        u = _eval_jet(node.operand, env)
        return u if isinstance(node.op, ast.UAdd) else _Jet(-u.v, -u.d, -u.dd)
    args = [_eval_jet(a, env) for a in node.args]
    return _D2[node.func.id](*args) if len(args) == 2 else _j_fun(node.func.id, args[0])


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

    def derivatives(self, var, **values):
        """(f, df/dvar, d2f/dvar2) as floats at scalar values of the names (var among them),
        exact to round-off (forward-mode differentiation of the tree, not differences);
        piecewise functions (abs, floor, min, ...) take the derivative of the branch they are on."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ExpressionError(f"'{self.text}': no value for {', '.join(missing)}")
        env = {k: (_Jet(v, 1.0) if k == var else _Jet(v)) for k, v in values.items()}
        with np.errstate(all="ignore"):
            try:
                j = _eval_jet(self._body, env)
            except (ArithmeticError, ValueError, TypeError) as exc:
                raise ExpressionError(f"'{self.text}' cannot be evaluated: {exc}") from None
        return float(j.v), float(j.d), float(j.dd)

    def __repr__(self):
        return f"Expression({self.text!r})"


def compile_expression(text, names=()):
    """An Expression of `text` that may use `names` (and pi, e, FUNCTIONS)."""
    return Expression(text, names)
