"""Compiled dynamics of a MultibodyPlant, generated from Drake's symbolic scalar type.

Nothing here is derived by hand. The plant is converted with ``plant.ToSymbolic()``, its
positions and velocities are set to symbolic ``Variable``\\ s, and Drake computes

* ``mass_matrix(q) -> (nv, nv)``                    ``CalcMassMatrix``
* ``bias(q, v) -> (nv,)``                           ``CalcBiasTerm`` (C(q, v) v)
* ``gravity(q) -> (nv,)``                           ``CalcGravityGeneralizedForces``
* ``points(q) -> (npts, 3)``                        ``CalcPointsPositions`` in world
* ``point_jacobians(q) -> (npts*nr, nv)``           ``CalcJacobianTranslationalVelocity`` (kV, world)
* ``point_bias(q, v) -> (npts*nr,)``                ``CalcBiasTranslationalAcceleration`` (Jdot v)
* ``dynamics(x) -> (nv, nv + 1)``                   ``[M(q) | tau_g(q) - C(q, v) v]`` in one function of
                                                    the state ``x = [q, v, ...]`` (read in place, no
                                                    slices), so shared sub-expressions (sines,
                                                    cosines, ...) are computed once: a simulator's rhs

where ``nr = len(rows)`` (default all three of x, y, z); point k's rows come in the
block ``k*nr:(k+1)*nr``. The resulting expression graphs are walked directly (no
SymPy), every structurally distinct node is hash-consed once, and each function is
emitted as straight-line Python over one local per distinct non-trivial node, in
topological order, decorated with ``numba.njit(cache=True)``. Every function ``f`` also
has an allocation-free ``f_into(..., out)`` twin.

Drake's expressions are DAGs whose unfolded trees are enormous (an 8-joint 3-D chain's
mass matrix prints to ~4.5 GB), and pydrake exposes neither the cell pointer nor a
cached hash (``hash(e == x)`` recomputes the hash recursively). The walk therefore
keys visited nodes by the 8-byte ``BoxedCell`` word of the C++ ``Expression`` (the
NaN-boxed cell pointer, or the constant's bits), read through ``ctypes``; see
``_cell_word``. That key only decides what is *skipped*: every hit is confirmed with
``Expression.EqualTo`` (constant time for one shared cell), all visited expressions are
kept alive during the walk so no address is reused, and structural identity is decided
on our own hash-consed nodes. A failed self-check of the layout raises
``CodegenError`` instead of guessing.

``load_plant_functions`` keys the generated source by a hash of the model (topology,
inertias, frame poses, gravity, the points and rows, a numeric fingerprint of the
double-valued plant, the Drake version and ``CODEGEN_VERSION``), writes it atomically
into a cache folder as ``<name>_<hash>.py`` and imports it, so a second process reuses
both the source and numba's on-disk machine code.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import math
import os
import re
import struct
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

CODEGEN_VERSION = "4"
HEAD_ROWS = 3  # rows of dynamics_head
FUNCTIONS = ("mass_matrix", "bias", "gravity", "points", "point_jacobians", "point_bias", "dynamics")
QV_FUNCTIONS = ("bias", "point_bias")  # the functions of (q, v)
X_FUNCTIONS = ("dynamics",)  # the functions of the state x = [q, v, ...] (one array, read in place)

# What load_plant_functions did in this process (tests read it).
STATS = {"generated": 0, "cache_hits": 0}


class CodegenError(RuntimeError):
    """The plant or one of its expressions cannot be turned into code."""


# ---- identity of Drake expression cells ---------------------------------------------------
_PTR_OFFSET = 2 * ctypes.sizeof(ctypes.c_void_p)  # after PyObject_HEAD: pybind11's value pointer
_layout_checked = False


def _cell_word(e) -> int:
    """The 8-byte ``BoxedCell`` word of a pydrake ``Expression``: constant bits or boxed cell pointer."""
    p = ctypes.c_void_p.from_address(id(e) + _PTR_OFFSET).value
    return ctypes.c_uint64.from_address(p).value


def _check_layout() -> None:
    """Refuse to walk if the pybind11/BoxedCell layout is not the one ``_cell_word`` assumes."""
    global _layout_checked
    if _layout_checked:
        return
    from pydrake.symbolic import Expression, Variable, sin

    bits = lambda c: struct.unpack("<Q", struct.pack("<d", c))[0]
    ok = sys.byteorder == "little" and ctypes.sizeof(ctypes.c_void_p) == 8
    c1, c2 = Expression(2.5), Expression(-1.0)  # kept alive while their memory is read
    if ok:
        p = ctypes.c_void_p.from_address(id(c1) + _PTR_OFFSET).value
        ok = bool(p) and p % 8 == 0
    if ok:
        ok = _cell_word(c1) == bits(2.5) and _cell_word(c2) == bits(-1.0)
    if ok:
        x = Variable("x")
        e = sin(x + 1.0)
        a, b = e.Unapply()[1][0], e.Unapply()[1][0]  # two wrappers of one shared cell (x + 1)
        f, g = sin(x), sin(x)  # two distinct cells
        ok = _cell_word(a) == _cell_word(b) and _cell_word(f) != _cell_word(g)
        ok = ok and (_cell_word(a) >> 52) & 0x7FF == 0x7FF  # a NaN-boxed pointer
    if not ok:
        raise CodegenError(
            "pydrake Expression memory layout is not the expected pybind11 simple layout with a "
            "NaN-boxed BoxedCell; codegen cannot identify shared sub-expressions"
        )
    _layout_checked = True


# ---- the expression graph -----------------------------------------------------------------
_UNARY = {
    "Sin": "math.sin",
    "Cos": "math.cos",
    "Tan": "math.tan",
    "Sqrt": "math.sqrt",
    "Abs": "abs",
    "Exp": "math.exp",
    "Log": "math.log",
    "Asin": "math.asin",
    "Acos": "math.acos",
    "Atan": "math.atan",
    "Sinh": "math.sinh",
    "Cosh": "math.cosh",
    "Tanh": "math.tanh",
    "Ceil": "math.ceil",
    "Floor": "math.floor",
}
_BINARY = {"Atan2": "math.atan2", "Max": "max", "Min": "min"}


class Graph:
    """Hash-consed nodes built from Drake expressions; ids are in topological order.

    A node is a tuple: ``("c", value)``, ``("in", array, index)``, ``("add", c, ((coef, id), ...))``,
    ``("mul", c, (id, ...))``, ``("pow", id, exponent_float)``, ``("powe", id, id)``,
    ``("div", id, id)``, ``(unary_kind, id)`` or ``(binary_kind, id, id)``.
    """

    def __init__(self, variables: dict[int, tuple[str, int]]):
        from pydrake.symbolic import Expression, ExpressionKind

        _check_layout()
        self._Expression, self._K = Expression, ExpressionKind
        self.variables = variables  # Variable id -> (array name, index)
        self.nodes: list[tuple] = []
        self._ids: dict[tuple, int] = {}
        self._word: dict[int, int] = {}  # cell word -> node id
        self._word_expr: dict[int, Any] = {}  # cell word -> an Expression holding it (keeps it alive)
        self._alive: list[Any] = []
        self.visited = 0

    def _node(self, key: tuple) -> int:
        i = self._ids.get(key)
        if i is None:
            i = self._ids[key] = len(self.nodes)
            self.nodes.append(key)
        return i

    def _sub_nodes(self, a: int, b: int) -> int:
        """The node of ``a - b`` (two node ids)."""
        if self.nodes[b] == ("c", 0.0):
            return a
        if self.nodes[a] == ("c", 0.0):
            return self._mul(-1.0, [b])
        return self._node(("add", 0.0, ((1.0, a), (-1.0, b))))

    def const(self, value: float) -> int:
        value = float(value)
        if not math.isfinite(value):
            raise CodegenError(f"non-finite constant {value} in an expression")
        return self._node(("c", value + 0.0))  # -0.0 -> 0.0

    def _mul(self, c: float, factors: Sequence[int]) -> int:
        if c == 0.0:
            return self.const(0.0)
        if not factors:
            return self.const(c)
        if c == 1.0 and len(factors) == 1:
            return factors[0]
        return self._node(("mul", c, tuple(factors)))

    def _lookup(self, e) -> int | None:
        w = _cell_word(e)
        i = self._word.get(w)
        if i is not None and not self._word_expr[w].EqualTo(e):
            raise CodegenError("two different expressions share a cell word; the layout check is wrong")
        return i

    def add(self, e) -> int:
        """The node id of Drake expression ``e`` (iterative post-order walk)."""
        K, Expression = self._K, self._Expression
        if not isinstance(e, Expression):
            if isinstance(e, (float, int)):
                return self.const(e)
            e = Expression(e)
        pending: dict[int, tuple] = {}
        stack = [e]
        while stack:
            x = stack[-1]
            w = _cell_word(x)
            if w in self._word:
                stack.pop()
                continue
            kind = x.get_kind()
            if kind == K.Constant:
                i = self.const(x.Evaluate())
            elif kind == K.Var:
                var = x.Unapply()[1][0]
                slot = self.variables.get(var.get_id())
                if slot is None:
                    raise CodegenError(f"expression depends on an unexpected variable {var.get_name()}")
                i = self._node(("in", *slot))
            else:
                args = pending.get(w)
                if args is None:
                    args = x.Unapply()[1]
                    pending[w] = args
                    self._alive.append(args)
                    missing = [a for a in args if isinstance(a, Expression) and _cell_word(a) not in self._word]
                    if missing:
                        stack.extend(missing)
                        continue
                i = self._build(kind, args)
                del pending[w]
            self._word[w] = i
            self._word_expr[w] = x
            self._alive.append(x)
            self.visited += 1
            stack.pop()
        i = self._lookup(e)
        assert i is not None
        return i

    def _ref(self, a) -> int:
        if isinstance(a, self._Expression):
            i = self._lookup(a)
            assert i is not None, "child visited before its parent"
            return i
        return self.const(a)

    def _build(self, kind, args) -> int:
        name = kind.name
        if name == "Add":
            c = float(args[0])
            terms = []
            for a in args[1:]:
                i = self._ref(a)
                node = self.nodes[i]
                if node[0] == "mul":  # split a numeric coefficient off the term
                    terms.append((node[1], self._mul(1.0, node[2])))
                elif node[0] == "c":
                    c += node[1]
                else:
                    terms.append((1.0, i))
            terms = [(k, t) for k, t in terms if k != 0.0]
            if not terms:
                return self.const(c)
            if c == 0.0 and len(terms) == 1:
                return self._mul(terms[0][0], [terms[0][1]])
            return self._node(("add", c + 0.0, tuple(terms)))
        if name == "Mul":
            c = float(args[0])
            factors = []
            for a in args[1:]:
                i = self._ref(a)
                node = self.nodes[i]
                if node[0] == "c":
                    c *= node[1]
                elif node[0] == "mul":
                    c *= node[1]
                    factors.extend(node[2])
                else:
                    factors.append(i)
            return self._mul(c, factors)
        if name == "Pow":
            base, expo = self._ref(args[0]), self._ref(args[1])
            if self.nodes[expo][0] == "c":
                p = self.nodes[expo][1]
                if p == 1.0:
                    return base
                if p == 0.0:
                    return self.const(1.0)
                return self._node(("pow", base, p))
            return self._node(("powe", base, expo))
        if name == "Div":
            return self._node(("div", self._ref(args[0]), self._ref(args[1])))
        if name in _UNARY:
            return self._node((name, self._ref(args[0])))
        if name in _BINARY:
            return self._node((name, self._ref(args[0]), self._ref(args[1])))
        raise CodegenError(
            f"unsupported symbolic expression kind {name} (supported: Constant, Var, Add, Mul, Div, Pow, "
            f"{', '.join(sorted(set(_UNARY) | set(_BINARY)))})"
        )


# ---- emission -----------------------------------------------------------------------------
def _lit(x: float) -> str:
    s = repr(float(x))
    return f"({s})" if s.startswith("-") else s


def _emit_node(node: tuple, name) -> tuple[str, int]:
    """Python source of one node's value (from its children's names) and its operation count."""
    op = node[0]
    if op == "add":
        c, terms = node[1], node[2]
        parts, ops = [], 0
        for k, t in terms:
            if k == 1.0:
                parts.append(("+", name(t)))
            elif k == -1.0:
                parts.append(("-", name(t)))
            elif k < 0:
                parts.append(("-", f"{_lit(-k)}*{name(t)}"))
                ops += 1
            else:
                parts.append(("+", f"{_lit(k)}*{name(t)}"))
                ops += 1
        if c != 0.0:
            parts.insert(0, ("+", _lit(c)))
        first_sign, first = parts[0]
        src = first if first_sign == "+" else f"-{first}"
        for sign, p in parts[1:]:
            src += f" {sign} {p}"
        return src, ops + len(parts) - 1 + (first_sign == "-")
    if op == "mul":
        c, factors = node[1], node[2]
        body = "*".join(name(f) for f in factors)
        ops = len(factors) - 1
        if c == 1.0:
            return body, ops
        if c == -1.0:
            return f"-({body})" if len(factors) > 1 else f"-{body}", ops + 1
        return f"{_lit(c)}*{body}", ops + 1
    if op == "pow":
        b, p = name(node[1]), node[2]
        if p == int(p) and 1 < abs(p) <= 4:
            body = "*".join([b] * int(abs(p)))
            if p > 0:
                return body, int(abs(p)) - 1
            return f"1.0/({body})", int(abs(p))
        if p == -1.0:
            return f"1.0/{b}", 1
        if p == 0.5:
            return f"math.sqrt({b})", 1
        return f"{b}**{_lit(p)}", 1
    if op == "powe":
        return f"{name(node[1])}**{name(node[2])}", 1
    if op == "div":
        return f"{name(node[1])}/{name(node[2])}", 1
    if op in _UNARY:
        return f"{_UNARY[op]}({name(node[1])})", 1
    if op in _BINARY:
        return f"{_BINARY[op]}({name(node[1])}, {name(node[2])})", 1
    raise CodegenError(f"cannot emit node {node!r}")


@dataclass
class _Output:
    """One generated function: its inputs, the output shape, and (index, node id) entries."""

    name: str
    args: tuple[str, ...]
    shape: tuple[int, ...]
    entries: list[tuple[tuple[int, ...], int]]
    doc: str
    inputs_from: dict[str, tuple[str, int]] | None = None  # input array -> (argument, offset) when remapped
    ops: int = 0
    temps: int = 0


def _emit_function(g: Graph, out: _Output, decorator: str) -> str:
    # reachable nodes, emitted in id (= topological) order
    need: set[int] = set()
    stack = [i for _, i in out.entries]
    while stack:
        i = stack.pop()
        if i in need:
            continue
        need.add(i)
        node = g.nodes[i]
        op = node[0]
        if op == "add":
            stack.extend(t for _, t in node[2])
        elif op == "mul":
            stack.extend(node[2])
        elif op in ("pow",) or op in _UNARY:
            stack.append(node[1])
        elif op in ("powe", "div") or op in _BINARY:
            stack.extend(node[1:3])
    names: dict[int, str] = {}
    inputs: list[tuple[str, int]] = []
    for i in sorted(need):
        node = g.nodes[i]
        if node[0] == "c":
            names[i] = _lit(node[1])
        elif node[0] == "in":
            names[i] = f"{node[1]}{node[2]}"
            inputs.append((node[1], node[2]))
    remap = out.inputs_from or {}
    lines = [
        f"    {a}{k} = {remap[a][0]}[{remap[a][1] + k}]" if a in remap else f"    {a}{k} = {a}[{k}]"
        for a, k in sorted(inputs)
    ]
    ops = temps = 0
    for i in sorted(need):
        if i in names:
            continue
        src, n = _emit_node(g.nodes[i], names.__getitem__)
        names[i] = f"t{temps}"
        lines.append(f"    t{temps} = {src}")
        temps += 1
        ops += n
    for idx, i in out.entries:
        lines.append(f"    out[{', '.join(map(str, idx))}] = {names[i]}")
    if not out.entries:
        lines.append("    pass")
    out.ops, out.temps = ops, temps
    args = ", ".join(out.args)
    alloc = f"np.empty({out.shape!r})"
    return (
        f"{decorator}\n"
        f"def {out.name}_into({args}, out):\n"
        f'    """{out.doc} Writes into out{list(out.shape)}; {ops} operations."""\n'
        + "\n".join(lines)
        + f"\n\n\n{decorator}\n"
        f"def {out.name}({args}):\n"
        f'    """{out.doc} Returns a new array of shape {out.shape}."""\n'
        f"    out = {alloc}\n"
        f"    {out.name}_into({args}, out)\n"
        f"    return out\n"
    )


# ---- plants -------------------------------------------------------------------------------
def _normalize_points(points) -> list[tuple[str, tuple[float, float, float]]]:
    """``(body_name, offset)`` pairs, from pairs or from ``plants.contract.Point``-like objects."""
    res = []
    for p in points:
        if hasattr(p, "body") and hasattr(p, "offset"):
            body, off = p.body, p.offset
        else:
            body, off = p
        off = tuple(float(x) for x in off)
        if len(off) != 3:
            raise ValueError(f"point offset {off} is not 3-D")
        res.append((str(body), off))
    return res


def _normalize_rows(rows) -> tuple[int, ...]:
    rows = (0, 1, 2) if rows is None else tuple(int(r) for r in rows)
    if not rows or any(r not in (0, 1, 2) for r in rows) or len(set(rows)) != len(rows):
        raise ValueError(f"rows must be distinct translational directions among 0, 1, 2; got {rows}")
    return rows


def _check_plant(plant) -> None:
    if not plant.is_finalized():
        raise CodegenError("the plant must be finalized")
    if plant.num_positions() != plant.num_velocities():
        raise CodegenError(
            f"codegen needs qdot = v; the plant has {plant.num_positions()} positions and {plant.num_velocities()} "
            "velocities"
        )


def _symbolic_gravity(splant, qs):
    """tau_g(q) of the symbolic plant.

    ``CalcGravityGeneralizedForces`` on ``MultibodyPlant_[Expression]`` takes time that
    grows ~40x per joint (20 s for a 7-joint 3-D chain, drake 1.51). When gravity is the
    plant's only force element the same vector is ``-ID(q, v=0, vdot=0, f)`` with ``f``
    the force elements' contribution at v = 0 (milliseconds); joint damping vanishes at
    v = 0. Otherwise fall back to the direct (slow) call.
    """
    import pydrake.symbolic as sym
    from pydrake.multibody.tree import MultibodyForces_

    nv = splant.num_velocities()
    ctx0 = splant.CreateDefaultContext()
    splant.SetPositions(ctx0, np.array([sym.Expression(x) for x in qs]))
    splant.SetVelocities(ctx0, np.zeros(nv))
    if splant.num_force_elements() != 1:
        return splant.CalcGravityGeneralizedForces(ctx0)
    forces = MultibodyForces_[sym.Expression](splant)
    splant.CalcForceElementsContribution(ctx0, forces)
    tau = splant.CalcInverseDynamics(ctx0, np.zeros(nv), forces)
    return [-e for e in tau]  # (numpy's negative on the object array trips on NaN-boxing's FP flags)


def _qdot_is_v(plant) -> bool:
    from pydrake.multibody.tree import JointIndex

    kinds = {plant.get_joint(JointIndex(j)).type_name() for j in range(plant.num_joints())}
    return kinds <= {"revolute", "prismatic", "weld"}


@dataclass
class GeneratedPlant:
    """The source of a generated module and what it took to make it."""

    source: str
    seconds: float  # symbolic evaluation + walk + emission
    ops: dict[str, int] = field(default_factory=dict)
    temps: dict[str, int] = field(default_factory=dict)
    nodes: int = 0  # distinct nodes in the shared graph
    visited: int = 0  # Drake cells walked
    timings: dict[str, float] = field(default_factory=dict)


def generate(plant, points, rows=None, name: str = "plant") -> GeneratedPlant:
    """Generate the module source for ``plant`` (see ``generate_plant_functions``) with its statistics."""
    import pydrake.symbolic as sym
    from pydrake.multibody.tree import JacobianWrtVariable

    t0 = time.perf_counter()
    _check_plant(plant)
    pts, rows = _normalize_points(points), _normalize_rows(rows)
    nq, nv, nr = plant.num_positions(), plant.num_velocities(), len(rows)
    splant = plant.ToSymbolic()
    ctx = splant.CreateDefaultContext()
    qs = [sym.Variable(f"q{i}") for i in range(nq)]
    vs = [sym.Variable(f"v{i}") for i in range(nv)]
    splant.SetPositions(ctx, np.array([sym.Expression(x) for x in qs]))
    splant.SetVelocities(ctx, np.array([sym.Expression(x) for x in vs]))
    variables = {x.get_id(): ("q", i) for i, x in enumerate(qs)} | {x.get_id(): ("v", i) for i, x in enumerate(vs)}
    world = splant.world_frame()
    frames = [(splant.GetBodyByName(b).body_frame(), np.array(off, float).reshape(3, 1)) for b, off in pts]

    M = splant.CalcMassMatrix(ctx)
    C = splant.CalcBiasTerm(ctx)
    G = _symbolic_gravity(splant, qs)
    P = [splant.CalcPointsPositions(ctx, f, p, world)[:, 0] for f, p in frames]
    J = [splant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, f, p, world, world) for f, p in frames]
    A = [
        splant.CalcBiasTranslationalAcceleration(ctx, JacobianWrtVariable.kV, f, p, world, world)[:, 0]
        for f, p in frames
    ]
    t1 = time.perf_counter()

    g = Graph(variables)
    nm = lambda e: g.add(e)
    m_entries = []
    for i in range(nv):
        for j in range(i + 1):
            k = nm(M[i, j])
            m_entries.append(((i, j), k))
            if i != j:
                m_entries.append(((j, i), k))  # M is symmetric: emit one triangle
    outs = [
        _Output("mass_matrix", ("q",), (nv, nv), m_entries, "Mass matrix M(q) (CalcMassMatrix)."),
        _Output(
            "bias", ("q", "v"), (nv,), [((i,), nm(C[i])) for i in range(nv)], "Bias term C(q, v) v (CalcBiasTerm)."
        ),
        _Output(
            "gravity",
            ("q",),
            (nv,),
            [((i,), nm(G[i])) for i in range(nv)],
            "Generalized gravity forces tau_g(q) (CalcGravityGeneralizedForces).",
        ),
        _Output(
            "points",
            ("q",),
            (len(pts), 3),
            [((k, r), nm(P[k][r])) for k in range(len(pts)) for r in range(3)],
            "World positions of the points, one row each (CalcPointsPositions).",
        ),
        _Output(
            "point_jacobians",
            ("q",),
            (len(pts) * nr, nv),
            [((k * nr + a, j), nm(J[k][r, j])) for k in range(len(pts)) for a, r in enumerate(rows) for j in range(nv)],
            f"Translational velocity Jacobians wrt v in world, rows {list(rows)} of each point.",
        ),
        _Output(
            "point_bias",
            ("q", "v"),
            (len(pts) * nr,),
            [((k * nr + a,), nm(A[k][r])) for k in range(len(pts)) for a, r in enumerate(rows)],
            f"Jdot v of the points in world, rows {list(rows)} of each point (CalcBiasTranslationalAcceleration).",
        ),
    ]
    # tau_g - C v as one node per row, on our graph (its children are shared with gravity and bias)
    gmc = [g._sub_nodes(nm(G[i]), nm(C[i])) for i in range(nv)]
    outs.append(
        _Output(
            "dynamics",
            ("x",),
            (nv, nv + 1),
            m_entries + [((i, nv), gmc[i]) for i in range(nv)],
            "M(q) in columns 0..nv-1 and tau_g(q) - C(q, v) v in column nv, fused; x = [q, v, ...].",
            inputs_from={"q": ("x", 0), "v": ("x", nq)},
        )
    )
    nh = min(HEAD_ROWS, nv)  # the first rows only: a floating base's forces (the ground reaction)
    outs.append(
        _Output(
            "dynamics_head",
            ("x",),
            (nh, nv + 1),
            [(ij, k) for ij, k in m_entries if ij[0] < nh] + [((i, nv), gmc[i]) for i in range(nh)],
            f"Rows 0..{nh - 1} of dynamics (for the forces on a base whose coordinates come first).",
            inputs_from={"q": ("x", 0), "v": ("x", nq)},
        )
    )
    t2 = time.perf_counter()

    decorator = '@njit(cache=True, error_model="numpy", nogil=True)'
    # The fused dynamics has one caller in the compiled engine (its right-hand side), which
    # inlines it: no call overhead in the innermost loop, one copy of the code.
    inline = '@njit(cache=True, error_model="numpy", nogil=True, inline="always")'
    bodies = [_emit_function(g, o, inline if o.name == "dynamics" else decorator) for o in outs]
    t3 = time.perf_counter()
    ops = {o.name: o.ops for o in outs}
    temps = {o.name: o.temps for o in outs}
    header = (
        f'"""Generated by plants.engines.codegen (version {CODEGEN_VERSION}) for plant {name!r}. Do not edit.\n\n'
        f"Points (body, offset): {pts!r}; Jacobian rows {list(rows)}.\n"
        f"Operations per function: {ops}.\n"
        '"""\n'
        "import math\n\n"
        "import numpy as np\n"
        "from numba import njit\n\n"
        f"NAME = {name!r}\n"
        f"CODEGEN_VERSION = {CODEGEN_VERSION!r}\n"
        f"NQ = {nq}\n"
        f"NV = {nv}\n"
        f"QDOT_IS_V = {_qdot_is_v(plant)!r}  # every joint revolute, prismatic or weld\n"
        f"POINTS = {pts!r}\n"
        f"ROWS = {rows!r}\n"
        f"OPS = {ops!r}\n"
        f"FUNCTIONS = {FUNCTIONS!r}\n\n\n"
    )
    source = header + "\n\n".join(bodies)
    return GeneratedPlant(
        source=source,
        seconds=t3 - t0,
        ops=ops,
        temps=temps,
        nodes=len(g.nodes),
        visited=g.visited,
        timings={"symbolic": t1 - t0, "walk": t2 - t1, "emit": t3 - t2},
    )


def generate_plant_functions(plant, points, rows_for_jacobians=None, name: str = "plant") -> str:
    """Python source of a module of ``numba.njit(cache=True)`` functions of ``plant``'s dynamics.

    ``points`` lists ``(body_name, (x, y, z))`` offsets in the body frame (or objects with
    ``.body`` and ``.offset``); ``rows_for_jacobians`` picks the translational directions
    (0 x, 1 y, 2 z) kept in ``point_jacobians`` and ``point_bias`` (default: all three,
    giving ``(npts*3, nv)`` and ``(npts*3,)``). See the module docstring for the functions.
    """
    return generate(plant, points, rows_for_jacobians, name).source


# ---- the cache ----------------------------------------------------------------------------
def default_cache_dir() -> Path:
    env = os.environ.get("LEGSIM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "legsim" / "codegen"


def _fh(x) -> str:
    return ",".join(float(v).hex() for v in np.asarray(x, float).ravel())


def model_key(plant, points, rows=None) -> str:
    """A hash of everything the generated functions depend on; cheap (double-valued calls only).

    Topology (bodies, joints with their types, axes and frame poses, coordinate order),
    inertias, gravity, the points and rows, the Drake and codegen versions, and a numeric
    fingerprint: the six quantities of the double-valued plant at two fixed states.
    """
    from importlib.metadata import version

    from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable, JointIndex

    _check_plant(plant)
    pts, rows = _normalize_points(points), _normalize_rows(rows)
    ctx = plant.CreateDefaultContext()
    # The generator's own source is part of the key: an edited emitter never reuses old code.
    source = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]
    parts = [f"codegen {CODEGEN_VERSION} {source}", f"drake {version('drake')}", f"points {pts!r}", f"rows {rows!r}"]
    parts.append(
        f"nq {plant.num_positions()} nv {plant.num_velocities()} gravity {_fh(plant.gravity_field().gravity_vector())}"
    )
    for b in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(b))
        Sp = body.CalcSpatialInertiaInBodyFrame(ctx)
        parts.append(
            f"body {body.name()} {int(body.model_instance())} m {_fh(Sp.get_mass())} "
            f"com {_fh(Sp.get_com())} I {_fh(Sp.CalcRotationalInertia().CopyToFullMatrix3())}"
        )
    for j in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(j))
        extra = []
        for attr in ("revolute_axis", "translation_axis"):
            if hasattr(joint, attr):
                extra.append(f"{attr} {_fh(getattr(joint, attr)())}")
        fp, fc = joint.frame_on_parent(), joint.frame_on_child()
        parts.append(
            f"joint {joint.name()} {joint.type_name()} {fp.body().name()}->{fc.body().name()} "
            f"q{joint.position_start()}+{joint.num_positions()} v{joint.velocity_start()}+{joint.num_velocities()} "
            f"X_PF {_fh(fp.GetFixedPoseInBodyFrame().GetAsMatrix34())} "
            f"X_CM {_fh(fc.GetFixedPoseInBodyFrame().GetAsMatrix34())} " + " ".join(extra)
        )
    world = plant.world_frame()
    frames = [(plant.GetBodyByName(b).body_frame(), np.array(off, float).reshape(3, 1)) for b, off in pts]
    nq, nv = plant.num_positions(), plant.num_velocities()
    for s in (1, 2):
        q = np.array([math.sin(1.7 * s * (i + 1)) for i in range(nq)])
        v = np.array([math.cos(2.3 * s * (i + 1)) for i in range(nv)])
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        vals = [plant.CalcMassMatrix(ctx), plant.CalcBiasTerm(ctx), plant.CalcGravityGeneralizedForces(ctx)]
        for f, p in frames:
            vals.append(plant.CalcPointsPositions(ctx, f, p, world))
            vals.append(plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, f, p, world, world))
            vals.append(plant.CalcBiasTranslationalAcceleration(ctx, JacobianWrtVariable.kV, f, p, world, world))
        parts.append("state " + ";".join(_fh(x) for x in vals))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def _safe_name(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name) or "plant"
    return s if not s[0].isdigit() else f"p{s}"


def write_source(path: Path, source: str) -> None:
    """Write generated source atomically (temp file in the same folder, then a rename).

    If another process wrote the same file meanwhile, its file is kept (and numba's cache of it).
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        if not path.exists():
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def import_source(path: Path, modname: str):
    """Import a generated module from its file (once per process, under ``modname``)."""
    mod = sys.modules.get(modname)
    if mod is None:
        spec = importlib.util.spec_from_file_location(modname, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[modname] = mod
        try:
            spec.loader.exec_module(mod)
        except BaseException:
            del sys.modules[modname]
            raise
    return mod


def load_plant_functions(
    plant,
    points,
    rows=None,
    cache_dir: str | os.PathLike | None = None,
    name: str = "plant",
    warmup: bool = True,
    compile_workers: int = 1,
):
    """The generated module for ``plant``, from the cache when it is there.

    The source lives at ``<cache_dir>/<name>_<model_key>.py`` (written atomically: a temp
    file in the same folder, then ``os.replace``); numba caches the machine code next to
    it, so a second process pays neither generation nor compilation. ``cache_dir`` defaults
    to ``$LEGSIM_CACHE`` or ``~/.cache/legsim/codegen``.

    The module gets ``CODEGEN_INFO``: ``path``, ``key``, ``cache_hit``, ``generate_seconds``
    (0 on a hit), ``ops`` and, with ``warmup``, ``compile_seconds`` per function (the time of
    its first call, i.e. compiling or loading from numba's cache).

    ``compile_workers > 1``: when the source was just generated (so numba's cache is cold),
    compile the functions in that many fresh Python processes at once (numba compiles one
    function at a time per process), then load them here from numba's cache;
    ``CODEGEN_INFO["parallel_compile_seconds"]`` is that wall time.
    """
    name = _safe_name(name)
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    key = model_key(plant, points, rows)
    path = cache / f"{name}_{key}.py"
    info: dict[str, Any] = {"path": str(path), "key": key, "cache_hit": path.exists(), "generate_seconds": 0.0}
    if info["cache_hit"]:
        STATS["cache_hits"] += 1
    else:
        gen = generate(plant, points, rows, name)
        STATS["generated"] += 1
        info.update(generate_seconds=gen.seconds, generate_timings=gen.timings, nodes=gen.nodes, visited=gen.visited)
        write_source(path, gen.source)
    modname = f"_legsim_codegen_{name}_{key}"
    mod = import_source(path, modname)
    info["ops"] = dict(mod.OPS)
    if warmup and compile_workers > 1 and not info["cache_hit"]:
        t = time.perf_counter()
        _compile_in_workers(path, modname, dict(mod.OPS), compile_workers)
        info["parallel_compile_seconds"] = time.perf_counter() - t
    if warmup:
        info["compile_seconds"] = warm_up(mod)
    mod.CODEGEN_INFO = info
    return mod


def warm_up(mod) -> dict[str, float]:
    """Call every generated function once; returns seconds per function (compile or cache load)."""
    q, v = np.zeros(mod.NQ), np.zeros(mod.NV)
    times = {}
    for fn in FUNCTIONS:
        f = getattr(mod, fn)
        args = (q, v) if fn in QV_FUNCTIONS else (np.concatenate([q, v]),) if fn in X_FUNCTIONS else (q,)
        t = time.perf_counter()
        f(*args)
        times[fn] = time.perf_counter() - t
    return times


_WORKER = """
import importlib.util, sys
path, modname, fns = sys.argv[1], sys.argv[2], sys.argv[3:]
spec = importlib.util.spec_from_file_location(modname, path)
mod = importlib.util.module_from_spec(spec)
sys.modules[modname] = mod
spec.loader.exec_module(mod)
import numpy as np
q, v = np.zeros(mod.NQ), np.zeros(mod.NV)
for fn in fns:
    getattr(mod, fn)(*((q, v) if fn in ("bias", "point_bias") else (np.concatenate([q, v]),) if fn == "dynamics" else
    (q,)))
"""


def compile_in_background(mod, functions: Sequence[str]):
    """Start a Python process that compiles ``functions`` of the generated module ``mod`` into numba's
    on-disk cache and return it (``Popen``; the caller waits for it). A process that needs them later
    loads them from the cache instead of compiling them, if the worker got there first (numba writes
    its cache files whole); otherwise it compiles them itself. Nothing is started on a cache hit."""
    import subprocess

    if mod.CODEGEN_INFO.get("cache_hit"):
        return None
    return subprocess.Popen(
        [sys.executable, "-c", _WORKER, mod.CODEGEN_INFO["path"], mod.__name__, *functions],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _compile_in_workers(path: Path, modname: str, ops: dict[str, int], workers: int) -> None:
    """Fill numba's cache for the module at ``path`` from ``workers`` processes (largest first)."""
    import subprocess

    bins: list[list[str]] = [[] for _ in range(min(workers, len(FUNCTIONS)))]
    load = [0] * len(bins)
    for fn in sorted(FUNCTIONS, key=lambda f: -ops.get(f, 0)):
        k = load.index(min(load))
        bins[k].append(fn)
        load[k] += ops.get(fn, 0) + 50
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _WORKER, str(path), modname, *b], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        for b in bins
        if b
    ]
    errors = []
    for p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            errors.append(err.decode(errors="replace")[-2000:])
    if errors:  # not fatal: the caller compiles in-process instead
        import warnings

        warnings.warn(f"codegen: a compile worker failed, compiling in-process instead:\n{errors[0]}", RuntimeWarning)
