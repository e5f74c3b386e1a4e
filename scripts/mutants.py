"""Mutants of a Python source file: single, plausible changes to its logic, found through its AST.

Each mutant is one edit of the source text at a node the AST locates (an operator, a constant, a name,
a call statement), so the rest of the file keeps its bytes. Operators:

* compare: ``<`` <-> ``<=``, ``>`` <-> ``>=``, ``==`` <-> ``!=``, ``in`` <-> ``not in``, ``is`` <-> ``is not``
* arith: ``+`` <-> ``-``, ``*`` <-> ``/``, ``//`` -> ``*``, ``%`` -> ``//``, ``**`` -> ``*``, ``@`` -> ``*``,
  ``&`` <-> ``|`` (also in augmented assignments)
* bool: ``and`` <-> ``or``; unary: ``not x`` -> ``x``, ``-x`` -> ``x``, ``~x`` -> ``x``
* number: ``n`` -> ``n + 1``; ``True`` <-> ``False``
* name: ``max`` <-> ``min``, ``argmax`` <-> ``argmin``, ``idxmax`` <-> ``idxmin``, ``maximum`` -> ``add``,
  ``any`` <-> ``all``, ``sum`` <-> ``mean``, ``break`` -> ``continue``
* delete: a call used as a statement (``x.update(...)``, ``tensor.index_add_(...)``) -> ``pass``

Not mutated: docstrings, strings, anything inside a ``raise`` (error messages and their formatting), an
f-string, an annotation, a call to ``print``/``tqdm``/``set_postfix``/``warnings.*``, and lines marked
``# pragma: no mutate``.
"""
from __future__ import annotations

import ast
import hashlib
from dataclasses import dataclass
from pathlib import Path

COMPARE = {ast.Lt: "<=", ast.LtE: "<", ast.Gt: ">=", ast.GtE: ">", ast.Eq: "!=", ast.NotEq: "==",
           ast.In: "not in", ast.NotIn: "in", ast.Is: "is not", ast.IsNot: "is"}
ARITH = {ast.Add: "-", ast.Sub: "+", ast.Mult: "/", ast.Div: "*", ast.FloorDiv: "*", ast.Mod: "//",
         ast.Pow: "*", ast.MatMult: "*", ast.BitAnd: "|", ast.BitOr: "&"}
TOKENS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!=", ast.In: "in",
          ast.NotIn: "not in", ast.Is: "is", ast.IsNot: "is not", ast.Add: "+", ast.Sub: "-", ast.Mult: "*",
          ast.Div: "/", ast.FloorDiv: "//", ast.Mod: "%", ast.Pow: "**", ast.MatMult: "@", ast.BitAnd: "&",
          ast.BitOr: "|", ast.And: "and", ast.Or: "or"}
NAMES = {"max": "min", "min": "max", "argmax": "argmin", "argmin": "argmax", "idxmax": "idxmin",
         "idxmin": "idxmax", "maximum": "add", "any": "all", "all": "any", "sum": "mean", "mean": "sum"}
QUIET_CALLS = {"print", "tqdm", "set_postfix", "warn", "simplefilter", "catch_warnings"}
PRAGMA = "pragma: no mutate"
OPERATOR_CHARS = [bytes([c]) for c in b"<>=!*/%@&|+-"]


@dataclass(frozen=True)
class Mutant:
    """One edit: replace bytes ``start..end`` of line ``line`` (1-based; ``end_line`` may differ) by ``new``."""

    path: str  # relative to the tree root
    line: int
    col: int
    end_line: int
    end_col: int
    new: str
    operator: str
    description: str
    scope: tuple[int, int] | None = None  # lines whose tests can see it: a default's function body
    import_time: bool = False  # outside every function body: run once, when the module is imported

    @property
    def lines(self) -> range:
        """The lines whose covering tests run this mutant (a default argument: its function's body)."""
        start, end = self.scope or (self.line, self.end_line)
        return range(start, end + 1)

    @property
    def id(self) -> str:
        key = f"{self.path}:{self.line}:{self.col}:{self.end_line}:{self.end_col}:{self.new}"
        return hashlib.sha1(key.encode()).hexdigest()[:10]

    def apply(self, source: bytes) -> bytes:
        """The mutated source (offsets are UTF-8 byte columns, as the AST gives them)."""
        lines = source.splitlines(keepends=True)
        head = b"".join(lines[:self.line - 1]) + lines[self.line - 1][:self.col]
        tail = lines[self.end_line - 1][self.end_col:] + b"".join(lines[self.end_line:])
        return head + self.new.encode() + tail


def _skipped_nodes(tree: ast.AST) -> set[int]:
    """ids of nodes inside a raise, an f-string, an annotation, a docstring or a quiet call."""
    roots: list[ast.AST] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Raise, ast.JoinedStr)):
            roots.append(node)
        elif isinstance(node, (ast.arg, ast.AnnAssign)) and node.annotation is not None:
            roots.append(node.annotation)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.returns is not None:
            roots.append(node.returns)
        elif isinstance(node, ast.Call) and _call_name(node) in QUIET_CALLS:
            roots.append(node)
        elif isinstance(node, ast.With) and any(isinstance(i.context_expr, ast.Call)
                                                and _call_name(i.context_expr) in QUIET_CALLS for i in node.items):
            roots.append(node)
    return {id(n) for root in roots for n in ast.walk(root)}


def _call_name(call: ast.Call) -> str | None:
    func = call.func
    return func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None


def _between(lines: list[bytes], start: tuple[int, int], end: tuple[int, int], token: str) -> tuple[int, int] | None:
    """The (line, col) of ``token`` in the source between two positions (skipping brackets and spaces)."""
    (l0, c0), (l1, c1) = start, end
    for line in range(l0, l1 + 1):
        text = lines[line - 1]
        lo = c0 if line == l0 else 0
        hi = c1 if line == l1 else len(text)
        segment = text[lo:hi]
        for found in _token_positions(segment, token.encode()):
            return line, lo + found
    return None


def _token_positions(segment: bytes, token: bytes):
    """Offsets of ``token`` in ``segment`` as a whole operator or word (``<`` never matches inside ``<=``)."""
    word = token[:1].isalpha()
    at = segment.find(token)
    while at >= 0:
        before, after = segment[:at], segment[at + len(token):]
        if word:
            whole = not (before[-1:].isalnum() or before[-1:] == b"_" or after[:1].isalnum() or after[:1] == b"_")
            whole = whole and not (token == b"in" and before.endswith(b"not "))
        else:
            whole = before[-1:] not in OPERATOR_CHARS and after[:1] not in OPERATOR_CHARS
        if whole:
            yield at
        at = segment.find(token, at + 1)


def _edits(node: ast.AST, lines: list[bytes]):
    """(line, col, end_line, end_col, new, operator, description) for every mutant of one node."""
    if isinstance(node, ast.Compare):
        left = node.left
        for op, right in zip(node.ops, node.comparators):
            token = TOKENS[type(op)]
            where = _between(lines, (left.end_lineno, left.end_col_offset), (right.lineno, right.col_offset), token)
            if where:
                yield (*where, where[0], where[1] + len(token), COMPARE[type(op)], "compare",
                       f"{token} -> {COMPARE[type(op)]}")
            left = right
    elif isinstance(node, (ast.BinOp, ast.AugAssign)) and type(node.op) in ARITH:
        left, right = (node.left, node.right) if isinstance(node, ast.BinOp) else (node.target, node.value)
        token = TOKENS[type(node.op)] + ("=" if isinstance(node, ast.AugAssign) else "")
        where = _between(lines, (left.end_lineno, left.end_col_offset), (right.lineno, right.col_offset), token)
        if where:
            new = ARITH[type(node.op)] + ("=" if isinstance(node, ast.AugAssign) else "")
            yield (*where, where[0], where[1] + len(token), new, "arith", f"{token} -> {new}")
    elif isinstance(node, ast.BoolOp):
        token = TOKENS[type(node.op)]
        new = "or" if token == "and" else "and"
        for a, b in zip(node.values, node.values[1:]):
            where = _between(lines, (a.end_lineno, a.end_col_offset), (b.lineno, b.col_offset), token)
            if where:
                yield (*where, where[0], where[1] + len(token), new, "bool", f"{token} -> {new}")
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.Not, ast.USub, ast.Invert)):
        operand = ast.get_source_segment(b"".join(lines).decode(), node.operand)
        if operand is not None and not (isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant)
                                        and node.operand.value == 0):
            text = f"({operand})"
            yield (node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, text, "unary",
                   f"drop {type(node.op).__name__.lower()}")
    elif isinstance(node, ast.Constant) and type(node.value) in (int, float, bool):
        value = node.value
        new = repr(not value) if isinstance(value, bool) else repr(value + 1)
        yield (node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, new, "number",
               f"{value!r} -> {new}")
    elif isinstance(node, ast.Attribute) and node.attr in NAMES:
        end = node.end_col_offset
        yield (node.end_lineno, end - len(node.attr), node.end_lineno, end, NAMES[node.attr], "name",
               f".{node.attr} -> .{NAMES[node.attr]}")
    elif isinstance(node, ast.Name) and node.id in NAMES and node.id != "maximum":
        yield (node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, NAMES[node.id], "name",
               f"{node.id} -> {NAMES[node.id]}")
    elif isinstance(node, ast.Break):
        yield (node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, "continue", "name",
               "break -> continue")
    elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Call):
        yield (node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, "pass", "delete",
               "call statement -> pass")


def _docstrings(tree: ast.AST) -> set[int]:
    found = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            found.add(id(body[0].value))
    return found


def _main_guard(tree: ast.Module) -> set[int]:
    """ids of nodes in an ``if __name__ == "__main__":`` block (run as a script, never by a test import)."""
    found = set()
    for node in tree.body:
        if (isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and isinstance(node.test.left, ast.Name)
                and node.test.left.id == "__name__"):
            found |= {id(n) for n in ast.walk(node)}
    return found


def _in_functions(tree: ast.AST) -> set[int]:
    """ids of the nodes inside some function's body (what runs when it is called, not at import)."""
    return {id(n) for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            for stmt in (node.body if isinstance(node.body, list) else [node.body]) for n in ast.walk(stmt)}


def _default_scopes(tree: ast.AST) -> dict[int, tuple[int, int]]:
    """ids of nodes in a function's default arguments -> the line span of that function's body."""
    scopes = {}
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = (node.body[0].lineno, node.end_lineno)
            for default in [*node.args.defaults, *(d for d in node.args.kw_defaults if d is not None)]:
                scopes.update({id(n): body for n in ast.walk(default)})
    return scopes


def mutants_of(root: Path, rel: str) -> list[Mutant]:
    """Every mutant of ``root / rel`` that still parses and differs from the original AST."""
    source = (root / rel).read_bytes()
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    skipped = _skipped_nodes(tree) | _docstrings(tree) | _main_guard(tree)
    scopes, called = _default_scopes(tree), _in_functions(tree)
    original = ast.dump(tree)
    found: dict[str, Mutant] = {}
    for node in ast.walk(tree):
        if id(node) in skipped or not hasattr(node, "lineno"):
            continue
        for line, col, end_line, end_col, new, operator, description in _edits(node, lines):
            if PRAGMA.encode() in lines[line - 1]:
                continue
            mutant = Mutant(rel, line, col, end_line, end_col, new, operator, description, scopes.get(id(node)),
                            id(node) not in called and id(node) not in scopes)
            try:
                changed = ast.dump(ast.parse(mutant.apply(source)))
            except SyntaxError:
                continue
            if changed != original:
                found.setdefault(mutant.id, mutant)
    return sorted(found.values(), key=lambda m: (m.line, m.col, m.new))
