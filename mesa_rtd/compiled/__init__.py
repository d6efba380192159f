"""Compiling plain-Python kernels with numba, for engines that equal the Python model bit for bit.

:func:`compile_functions` compiles a module's plain functions (the rules' :mod:`mesa_rtd.kernels`,
a model's physics) into numba dispatchers that call each other compiled, while the module stays
plain Python for the Mesa model. :func:`cache_folder` and :func:`cached` keep an engine's compiled
code on disk in a folder named after the sources its kernels inline, since numba stamps a cache
with the source of the file a function is defined in only; :func:`rebound` copies a kernel over
other globals (a plan's flags, a rule's step size), and :func:`splice` writes a kernel's pieces
into the one function numba compiles. :mod:`mesa_rtd.compiled.tables`
holds the compiled mirror of :class:`~mesa_rtd.SparseQTable` and its traces.

numba is imported here only: the rest of :mod:`mesa_rtd` runs without it.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import inspect
import os
import textwrap
from collections.abc import Callable, Iterable
from pathlib import Path
from types import FunctionType, ModuleType, SimpleNamespace
from typing import Any

import numba
from numba import njit

__all__ = [
    "RULE_KERNELS",
    "cache_folder",
    "cached",
    "compile_function",
    "compile_functions",
    "rebound",
    "source_digest",
    "splice",
]


def compile_functions(
    module: ModuleType, names: Iterable[str], extra: dict[str, Any] | None = None
) -> SimpleNamespace:
    """``module``'s functions ``names`` compiled (inlined where called), each calling the others.

    Each is a copy of the Python function over a namespace in which the others (and ``extra``,
    already compiled functions of other modules) are their compiled copies, so the module
    itself stays plain Python.

    Args:
        module: The module holding the plain functions.
        names: The functions to compile, each after those it calls.
        extra: Names its functions call that are compiled elsewhere.

    Returns:
        The numba dispatchers by name.
    """
    namespace = dict(vars(module))
    namespace.update(extra or {})
    compiled = {}
    for name in names:
        copy = rebound(getattr(module, name), namespace)
        namespace[name] = compiled[name] = njit(inline="always")(copy)
    return SimpleNamespace(**compiled)


def rebound(fn: Callable[..., Any], namespace: dict[str, Any], qualname: str | None = None) -> Any:
    """A copy of the plain function ``fn`` that reads its globals from ``namespace``.

    Args:
        fn: A plain Python function, or a numba dispatcher (its ``py_func`` is copied).
        namespace: The copy's globals.
        qualname: The copy's qualified name (``fn``'s if None).

    Returns:
        The copy, a plain function (same code, defaults and closure).
    """
    fn = getattr(fn, "py_func", fn)
    copy = FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__qualname__ = fn.__qualname__ if qualname is None else qualname
    return copy


def compile_function(fn: Callable[..., Any]) -> Any:
    """A plain-Python kernel taken as a value (a rule's step size, say), compiled once.

    Not inlined by numba (its inliner does not take a call with ``*parameters``); LLVM inlines
    a function this small anyway.
    """
    compiled = _COMPILED.get(fn)
    if compiled is None:
        compiled = _COMPILED[fn] = njit(fn)
    return compiled


_COMPILED: dict[Callable[..., Any], Any] = {}


def source_digest(*sources: Any) -> str:
    """A short hash of ``sources`` (modules, file paths or functions), in order."""
    digest = hashlib.sha256()
    for source in sources:
        code = getattr(source, "__code__", None)
        if isinstance(source, (str, Path)):
            digest.update(Path(source).read_bytes())
        elif code is not None:  # a function: its bytecode and constants, wherever it is defined
            digest.update(code.co_code)
            digest.update(repr(code.co_consts).encode())
            digest.update(repr(code.co_names).encode())
        else:
            digest.update(Path(source.__file__).read_bytes())
    return digest.hexdigest()[:16]


def cache_folder(name: str, *sources: Any) -> str:
    """Where an engine's kernels are cached: beside numba's usual cache, per source version."""
    root = numba.config.CACHE_DIR or os.path.join(os.path.dirname(__file__), "__pycache__")
    return os.path.join(root, f"{name}-{source_digest(*sources)}")


def cached(folder: str, **options: Any) -> Callable[[Callable[..., Any]], Any]:
    """``njit(cache=True, **options)`` with the disk cache in ``folder`` (chosen at decoration)."""

    def decorate(fn: Callable[..., Any]) -> Any:
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = folder
        try:
            return njit(cache=True, **options)(fn)
        finally:
            numba.config.CACHE_DIR = saved

    return decorate


def splice(fn: Callable[..., Any], helpers: Iterable[Callable[..., Any]]) -> Any:
    """``fn`` with each call of ``helpers`` replaced by the helper's body: one function to compile.

    A kernel written as a loop that calls its pieces keeps its pieces readable, but compiled
    calls cost the hot loop: numba's inliner increfs and decrefs every array handed to an
    inlined function whose body branches and loops, and a plain call passes every array's
    fields and stops LLVM optimising across it (for the arm's engine, each at half its speed
    or less). Splicing at the source gives numba the loop the pieces spell out, written once.

    A helper is spliced where it is called as a statement, ``helper(...)`` or
    ``targets = helper(...)``, with one distinct variable of the caller for each parameter, in
    order (so its body reads and writes them as the caller's, whatever they are named); its one
    ``return`` is its last statement, and becomes the assignment to ``targets``. Helpers are
    spliced into helpers too. A helper's other variables (those it assigns) are its own: they
    are renamed where spliced, so a loop variable ``k`` in a helper called inside the caller's
    loop over ``k`` does not overwrite the caller's.

    Args:
        fn: A plain Python function (a numba dispatcher's ``py_func`` is taken).
        helpers: The plain functions to splice wherever ``fn`` calls them by name.

    Returns:
        The spliced function, a plain function over ``fn``'s globals, defaults and name.

    Raises:
        ValueError: For a call that cannot be spliced, naming the helper and why.
    """
    fn = getattr(fn, "py_func", fn)
    helpers = [getattr(helper, "py_func", helper) for helper in helpers]
    bodies = {helper.__name__: _helper_body(helper) for helper in helpers}
    definition = _definition(fn)
    definition.decorator_list = []
    _Splicer(bodies).visit(definition)
    module = ast.fix_missing_locations(ast.Module([definition], []))
    # The spliced bodies read their own modules' globals.
    namespace = dict(fn.__globals__)
    for helper in helpers:
        for name in _globals_read(helper):
            value = helper.__globals__[name]
            if namespace.setdefault(name, value) is not value:
                raise ValueError(
                    f"splice: {helper.__name__} reads the global {name}, which "
                    f"{fn.__name__}'s module holds as another object"
                )
    defined: dict[str, Any] = {}
    exec(compile(module, fn.__code__.co_filename, "exec"), namespace, defined)
    code = defined[fn.__name__].__code__
    return FunctionType(code, namespace, fn.__name__, fn.__defaults__, fn.__closure__)


def _globals_read(fn: Callable[..., Any]) -> set[str]:
    """The names of ``fn``'s module globals that its body reads."""
    definition = _definition(fn)
    assigned = {argument.arg for argument in definition.args.args}
    loaded = set()
    for node in ast.walk(definition):
        if isinstance(node, ast.Name):
            (loaded if isinstance(node.ctx, ast.Load) else assigned).add(node.id)
    return {name for name in loaded - assigned if name in fn.__globals__}


def _definition(fn: Callable[..., Any]) -> ast.FunctionDef:
    """``fn``'s definition, parsed, at its lines in its file."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    ast.increment_lineno(tree, fn.__code__.co_firstlineno - 1)
    definition = tree.body[0]
    assert isinstance(definition, ast.FunctionDef)
    return definition


def _helper_body(helper: Callable[..., Any]) -> tuple[list[str], list[ast.stmt]]:
    """A helper's parameters and body without its docstring, checked for :func:`splice`."""
    definition = _definition(getattr(helper, "py_func", helper))
    body = list(definition.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    if not body:
        raise ValueError(f"splice: {definition.name} has no statements to splice")
    returns = [node for node in ast.walk(definition) if isinstance(node, ast.Return)]
    if len(returns) > 1 or (returns and body[-1] is not returns[0]):
        raise ValueError(f"splice: {definition.name} must return once, as its last statement")
    return [argument.arg for argument in definition.args.args], body


class _Renamer(ast.NodeTransformer):
    """Renames the variables of a spliced body that are the helper's own (:func:`splice`)."""

    def __init__(self, names: dict[str, str]) -> None:
        self.names = names

    @staticmethod
    def assigned(body: list[ast.stmt]) -> set[str]:
        """The names the statements assign (stores, loop targets, augmented assignments)."""
        return {
            node.id
            for statement in body
            for node in ast.walk(statement)
            if isinstance(node, ast.Name) and not isinstance(node.ctx, ast.Load)
        }

    def visit_Name(self, node: ast.Name) -> ast.Name:
        if node.id in self.names:
            return ast.copy_location(ast.Name(self.names[node.id], node.ctx), node)
        return node


class _Splicer(ast.NodeTransformer):
    """Replaces the statements that call a helper by its body (see :func:`splice`)."""

    def __init__(self, bodies: dict[str, tuple[list[str], list[ast.stmt]]]) -> None:
        self.bodies = bodies
        self.within: list[str] = []  # the helpers being spliced, outermost first
        self.spliced = 0  # splices so far: each splice's own variables get a number of its own

    def generic_visit(self, node: ast.AST) -> ast.AST:
        for name in ("body", "orelse"):
            statements = getattr(node, name, None)
            if isinstance(statements, list):
                setattr(node, name, [new for old in statements for new in self._spliced(old)])
        return super().generic_visit(node)

    def _spliced(self, statement: ast.stmt) -> list[ast.stmt]:
        call = statement.value if isinstance(statement, (ast.Assign, ast.Expr)) else None
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name)):
            return [statement]
        name = call.func.id
        if name not in self.bodies:
            return [statement]
        parameters, body = self.bodies[name]
        given = [argument.id if isinstance(argument, ast.Name) else None for argument in call.args]
        distinct = None not in given and len(set(given)) == len(given) == len(parameters)
        if call.keywords or not distinct:
            raise ValueError(
                f"splice: {name} must be called with {len(parameters)} distinct variables, "
                f"one for each of {', '.join(parameters)}"
            )
        if name in self.within:
            raise ValueError(f"splice: {name} calls itself, through {' → '.join(self.within)}")
        body = copy.deepcopy(body)
        self.spliced += 1
        # The parameters become the caller's variables; the helper's own, fresh ones.
        names = {own: f"{own}__{self.spliced}" for own in _Renamer.assigned(body)}
        names.update(zip(parameters, given, strict=True))
        renamer = _Renamer(names)
        body = [renamer.visit(node) for node in body]
        value = body.pop().value if isinstance(body[-1], ast.Return) else None
        if isinstance(statement, ast.Assign):
            if value is None:
                raise ValueError(f"splice: {name} returns nothing; call it as a statement")
            body.append(ast.Assign(statement.targets, value, lineno=statement.lineno))
        spliced = ast.Module(body, [])
        self.within.append(name)
        self.visit(spliced)  # helpers within the helper
        self.within.pop()
        return spliced.body


def _compile_rule_kernels() -> SimpleNamespace:
    from mesa_rtd import kernels

    return compile_functions(kernels, kernels.KERNELS)


#: The functions of :mod:`mesa_rtd.kernels` as compiled engines run them (numba dispatchers).
RULE_KERNELS = _compile_rule_kernels()
