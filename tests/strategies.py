"""Hypothesis strategies for tests/test_properties.py: specs, and corruptions of specs and gains files.

Valid specs are small (n <= 4, m <= 2, s <= 3, N <= 6) so that a design (one SDP) takes
a few hundredths of a second.  "Valid" means well-formed: every field has the right
type, shape and range, so cdr-design must answer 0 or 1 (an assumption may fail: the
graph is sometimes left without a spanning tree on purpose), never 2.

A corruption returns the corrupted document (or text) together with ``must_refuse``:
True only where the README's rules leave no doubt that the input is bad input (a
string where a number belongs, an unknown or duplicate key, a non-finite or
out-of-range number, a 1-D matrix); otherwise only the general properties apply.
"""

from __future__ import annotations

import copy
import json
import math
import re

import yaml
from hypothesis import strategies as st

# ------------------------------------------------------------------ valid specs

ENTRY = st.floats(-2.0, 2.0, allow_nan=False).map(lambda x: round(x, 3))
NONZERO = st.one_of(st.floats(0.2, 2.0), st.floats(-2.0, -0.2)).map(lambda x: round(x, 3))
WEIGHT = st.floats(0.1, 5.0).map(lambda x: round(x, 3))


def matrices(rows: int, cols: int, elements=ENTRY):
    return st.lists(st.lists(elements, min_size=cols, max_size=cols), min_size=rows, max_size=rows)


@st.composite
def exosystems(draw) -> list[list[float]]:
    """S block-diagonal: a 1x1 zero block (a constant) and/or one 2x2 rotation [[0, w], [-w, 0]]."""
    s = draw(st.integers(1, 3))
    w = draw(st.floats(0.25, 5.0).map(lambda x: round(x, 3)))
    rotation = [[0.0, w], [-w, 0.0]]
    if s == 1:
        return [[0.0]]
    if s == 2:
        return rotation
    zero_first = draw(st.booleans())
    if zero_first:
        return [[0.0, 0.0, 0.0], [0.0, 0.0, w], [0.0, -w, 0.0]]
    return [[0.0, w, 0.0], [-w, 0.0, 0.0], [0.0, 0.0, 0.0]]


def _matmul(B, F):
    return [[sum(B[i][k] * F[k][j] for k in range(len(F))) for j in range(len(F[0]))]
            for i in range(len(B))]


@st.composite
def systems(draw) -> dict:
    n = draw(st.integers(1, 4))
    m = draw(st.integers(1, 2))
    S = draw(exosystems())
    s = len(S)
    A = draw(matrices(n, n))
    B = draw(matrices(n, m, NONZERO))
    F = draw(matrices(m, s, NONZERO))
    out = {"A": A, "B": B, "S": S}
    how = draw(st.sampled_from(["F", "F", "F", "D", "both"]))
    if how in ("F", "both"):
        out["F"] = F
    if how in ("D", "both"):
        out["D"] = _matmul(B, F)
    if draw(st.booleans()):
        out["states"] = [f"x{k}" for k in range(n)]
    if draw(st.booleans()):
        out["inputs"] = [f"u{k}" for k in range(m)]
    return out


@st.composite
def graphs(draw, mode: str) -> tuple[dict, list, int]:
    """(graph section, agent names as written, leader index)."""
    N = draw(st.integers(2, 6))
    named = draw(st.booleans())
    names = [f"a{k}" for k in range(N)] if named else list(range(1, N + 1))
    leader = draw(st.integers(0, N - 1)) if mode == "leader-follower" else 0
    weighted = draw(st.booleans())
    pairs: dict[tuple[int, int], float] = {}

    def add(j: int, i: int) -> None:  # i receives j
        if i != j:
            pairs[(j, i)] = draw(WEIGHT) if weighted else 1.0

    spanning = draw(st.integers(0, 9)) < 8  # mostly a spanning tree, sometimes not
    order = draw(st.permutations(range(N)))
    if mode == "leader-follower":
        order = [leader] + [k for k in order if k != leader]
    if spanning:
        for pos in range(1, N):
            parent = order[draw(st.integers(0, pos - 1))]
            add(parent, order[pos])
    extra = draw(st.lists(st.tuples(st.integers(0, N - 1), st.integers(0, N - 1)), max_size=N))
    for j, i in extra:
        if mode == "leader-follower" and i == leader and draw(st.integers(0, 9)) < 9:
            continue  # the leader receives from no one (Assumption 6), nearly always
        add(j, i)
    if mode == "adaptive":  # undirected: every edge both ways with one weight
        for (j, i), w in list(pairs.items()):
            pairs[(i, j)] = w
    if not pairs:  # at least one edge
        a, b = (0, 1) if leader != 1 else (1, 0)
        add(a, b)
        if mode == "adaptive":
            pairs[(b, a)] = pairs[(a, b)]
    section: dict = {"agents": names if (named or draw(st.booleans())) else N}
    if draw(st.integers(0, 3)) == 0:
        adj = [[0.0] * N for _ in range(N)]
        for (j, i), w in pairs.items():
            adj[i][j] = w
        section["adjacency"] = adj
    else:
        edges = []
        for (j, i), w in sorted(pairs.items()):
            edges.append([names[j], names[i]] + ([w] if weighted or draw(st.booleans()) else []))
        section["edges"] = draw(st.permutations(edges))
    return section, names, leader


@st.composite
def specs(draw) -> dict:
    """A well-formed spec document (a dict, as YAML would load it)."""
    mode = draw(st.sampled_from(["leaderless", "adaptive", "leader-follower"]))
    system = draw(systems())
    n, m = len(system["A"]), len(system["B"][0])
    graph, names, leader = draw(graphs(mode))
    design: dict = {"mode": mode}
    K = draw(st.sampled_from(["omit", "auto", "zero", "lqr", "matrix"]))
    if K == "matrix":
        design["K"] = draw(matrices(m, n))
    elif K != "omit":
        design["K"] = K
    if mode == "leader-follower":
        if leader != 0 or draw(st.booleans()):
            design["leader"] = names[leader]
        if draw(st.booleans()):
            design["recipe"] = draw(st.sampled_from(["auto", "paper", "transpose", "qu", "optimal"]))
    if mode != "adaptive" and draw(st.booleans()):
        design["c"] = draw(st.floats(0.1, 50.0).map(lambda x: round(x, 3)))
    if draw(st.integers(0, 3)) == 0 or (mode == "adaptive" and draw(st.booleans())):
        design["c0"] = draw(st.floats(0.1, 10.0).map(lambda x: round(x, 3)))
    doc = {"name": draw(st.sampled_from(["p", "prop test", "ünïcode"])), "system": system,
           "graph": graph, "design": design}
    if draw(st.booleans()):
        doc["description"] = "generated by hypothesis"
    if draw(st.booleans()):
        N = len(names)
        sim: dict = {}
        if draw(st.booleans()):
            sim["horizon"] = draw(st.floats(0.5, 60.0).map(lambda x: round(x, 2)))
        if draw(st.booleans()):
            sim["seed"] = draw(st.integers(0, 10**6))
        if draw(st.booleans()):
            sim["tolerance"] = draw(st.sampled_from([1e-4, 1e-3, 0.01, 0.5]))
        if draw(st.booleans()):
            sim["samples"] = draw(st.integers(2, 300))
        if draw(st.booleans()):
            sim["x0"] = draw(matrices(N, n))
        doc["simulation"] = sim
    return doc


def dump_yaml(doc: dict, flow: bool | None = None) -> str:
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=flow, allow_unicode=True)


# --------------------------------------------------------------- spec corruptions

MATRIX_KEYS = {("system", "A"), ("system", "B"), ("system", "S"), ("system", "F"), ("system", "D"),
               ("graph", "adjacency"), ("simulation", "x0"), ("design", "K")}
NUMBER_KEYS = {("design", "c"), ("design", "c0"), ("simulation", "horizon"),
               ("simulation", "tolerance"), ("simulation", "samples"), ("simulation", "seed")}


def kind_of(doc: dict, path: tuple) -> str | None:
    """What the value at ``path`` of a spec document is, for the corruptions' rules."""
    head = tuple(p for p in path[:2] if isinstance(p, str))
    if len(path) == 4 and head in MATRIX_KEYS and isinstance(path[2], int):
        return "weight" if head == ("graph", "adjacency") else "entry"
    if len(path) == 2 and head in MATRIX_KEYS and isinstance(get(doc, path), list):
        return "matrix"
    if len(path) == 2 and head in NUMBER_KEYS:
        return head[1]
    if path[:2] == ("graph", "edges") and len(path) == 4:
        return "weight" if path[3] == 2 else "agent_ref"
    if path in {("design", "mode"), ("design", "recipe")}:
        return "enum"
    if path == ("name",):
        return "name"
    if path == ("graph", "agents"):
        return "agents"
    if len(path) == 1 and path[0] in ("system", "graph", "design"):
        return "section"
    return None


def get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


def put(doc, path, value):
    get(doc, path[:-1])[path[-1]] = value


def paths(node, prefix=()):
    """Every path into a document (mappings and lists), leaves and inner nodes."""
    out = []
    if isinstance(node, dict):
        items = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    else:
        return out
    for key, value in items:
        out.append(prefix + (key,))
        out.extend(paths(value, prefix + (key,)))
    return out


WRONG_TYPES = st.sampled_from([True, False, "1.0", "abc", None, [[[1.0]]], {"x": 1}, []])
HUGE = st.sampled_from([1e15, 1e300, -1e300, 10**400, 10**20])


@st.composite
def corrupted_specs(draw, valid=specs()) -> tuple[str | bytes, bool, str]:
    """(YAML text or bytes, must_refuse, what was done)."""
    doc = draw(valid)
    how = draw(st.sampled_from(["wrong type", "negative", "huge", "unknown key", "non-finite",
                                "1-D matrix", "duplicate key", "truncated", "random bytes"]))
    if how == "random bytes":
        return draw(st.binary(max_size=200)), True, how
    if how == "truncated":
        text = dump_yaml(doc, flow=draw(st.sampled_from([None, False, True])))
        cut = draw(st.integers(0, len(text) - 1))
        return text[:cut], False, f"{how} at {cut} of {len(text)}"
    if how == "duplicate key":
        text = dump_yaml(doc, flow=False)
        lines = text.splitlines(keepends=True)
        keys = [k for k, line in enumerate(lines) if re.match(r"^\s*[A-Za-z0-9_]+:", line)]
        k = draw(st.sampled_from(keys))
        lines.insert(k + 1, lines[k])
        return "".join(lines), True, f"{how}: line {lines[k].strip()!r}"
    all_paths = paths(doc)
    if how == "unknown key":
        sections = [()] + [p for p in all_paths if isinstance(get(doc, p), dict)]
        where = draw(st.sampled_from(sections))
        key = draw(st.sampled_from(["gain", "extra", "Kx", "a", "1"]))
        get(doc, where)[key] = draw(st.sampled_from([1, "x", None, [1]]))
        return dump_yaml(doc), True, f"{how} {key!r} in {where}"
    if how == "1-D matrix":
        options = [p for p in all_paths if kind_of(doc, p) == "matrix"]
        p = draw(st.sampled_from(options))
        put(doc, p, [x for row in get(doc, p) for x in row])
        return dump_yaml(doc), True, f"{how} at {p}"
    kinds = {p: kind_of(doc, p) for p in all_paths}
    # graph.agents as a huge count would make the parser build 10**9 names: that case
    # runs in a memory-limited subprocess (test_huge_agent_count_is_refused), not here
    typed = [p for p, k in kinds.items() if k is not None and not (k == "agents" and how == "huge")]
    p = draw(st.sampled_from(typed))
    kind = kinds[p]
    if how == "wrong type":
        value = draw(WRONG_TYPES)
        optional = kind in {"c", "c0", "horizon", "tolerance", "samples", "seed"} or p in {
            ("design", "recipe"), ("system", "F"), ("system", "D"), ("simulation", "x0"), ("design", "K")}
        # null means "absent" for an optional key; a string is a fine name
        refuse = not ((value is None and optional) or (kind == "name" and isinstance(value, str)))
    elif how == "negative":
        value = draw(st.sampled_from([-1, -1.0, -0.001, -10**6]))
        refuse = kind != "entry"  # a negative matrix entry is fine; a negative weight, count, gain is not
    elif how == "huge":
        value = draw(HUGE)
        refuse = kind != "seed"  # any seed >= 0 is legitimate; entries are capped at 1e12, etc.
    else:  # non-finite: never a valid value of any field
        value = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        refuse = True
    put(doc, p, value)
    return dump_yaml(doc), refuse, f"{how} {value!r} at {p} ({kind})"


# -------------------------------------------------------------- gains corruptions

#: Leaves whose every value cdr-verify re-derives or re-checks: changing their type must
#: never verify.  (format, mode, the embedded spec, the gains, the certificates that the
#: README lists, and the spec's hash.)
CHECKED = (("format",), ("mode",), ("spec",), ("gains",), ("certificates", "observer", "Q"),
           ("certificates", "observer", "lmi_max_eig"), ("certificates", "observer", "Q_min_eig"),
           ("certificates", "graph", "alpha"), ("certificates", "graph", "c_min"),
           ("certificates", "graph", "P"), ("certificates", "graph", "r0"),
           ("certificates", "graph", "recipe"), ("provenance", "spec_sha256"))


def checked(path: tuple) -> bool:
    return any(path[:len(c)] == c for c in CHECKED)


def leaves(doc) -> list[tuple]:
    return [p for p in paths(doc) if not isinstance(get(doc, p), (dict, list))]


def other_type(value):
    """Values of a type different from ``value``'s (a number's string is the nasty one)."""
    options = [json.dumps(value) if not isinstance(value, str) else True, True, None, [value],
               {"value": value}, 10**400, 1e300]
    kind = type(value)
    return [v for v in options if not (type(v) is kind or (value is None and v is None))
            and not (isinstance(value, bool) and isinstance(v, bool))]


def deep(depth: int, leaf=1.0):
    out = leaf
    for _ in range(depth):
        out = [out]
    return out


def dumps_with_duplicate(doc: dict, where: tuple, key: str, other, first: bool) -> str:
    """JSON text of ``doc`` in which the mapping at ``where`` repeats ``key`` with ``other``."""
    marker = "\u0000DUPLICATE\u0000"
    doc = copy.deepcopy(doc)
    target = get(doc, where)
    items = list(target.items())
    target.clear()
    for k, v in items:
        if k == key and first:
            target[marker] = None
        target[k] = v
        if k == key and not first:
            target[marker] = None
    text = json.dumps(doc, indent=1, ensure_ascii=False)
    pair = f"{json.dumps(key)}: {json.dumps(other)}"
    return text.replace(f"{json.dumps(marker)}: null", pair, 1)


def perturb(x: float, rel: float) -> float:
    y = x * (1.0 + rel) if x != 0.0 else rel
    if y == x:
        y = math.nextafter(x, math.inf)
    return y
