"""The house rules that keep the code a core plus plug-ins: no import cycles, a core that imports no robot or
study, and a repository whose text speaks to users (no work-log words, no links out of it, a short README)."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT

PACKAGES = ("legsim", "pipeline", "plants", "reports", "studies")
CORE = ("pipeline", "reports", "plants.engines")  # what may name no robot and no study
# appended to generated modules, not imported on their own
NOT_MODULES = {"plants/engines/compiled_loop.py", "plants/walker3d/engine_loop.py"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports anywhere in its body (function-level imports included)."""
    files = {
        _module_name(p): p
        for pkg in PACKAGES
        for p in (ROOT / pkg).rglob("*.py")
        if p.relative_to(ROOT).as_posix() not in NOT_MODULES
    }
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                # "from pkg import mod" imports the module pkg.mod where there is one
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            else:
                continue
            edges |= {t for t in targets if t in files and t != name}
        graph[name] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_import_graph_has_no_cycles():
    graph = import_graph()
    assert len(graph) > 40  # the walk found the project
    assert _cycles(graph) == []


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_the_core_imports_no_robot_and_no_study():
    """pipeline/, reports/ and plants/engines/ reach robots and studies through registries only."""
    graph = import_graph()
    robots = {
        m
        for m in graph
        if m.startswith("plants.")
        and m.split(".")[1] not in ("engines", "contract", "registry", "params", "kernel_lib", "multibody")
    }
    assert {m.split(".")[1] for m in robots} >= {"compass_gait", "planar_biped", "walker3d"}
    bad = {
        m: sorted(t for t in graph[m] if t in robots or t.startswith("studies")) for m in graph if m.startswith(CORE)
    }
    assert {m: t for m, t in bad.items() if t} == {}
    # nor does it name them, but to register or describe: no robot or study name in the core's code
    named = []
    for pkg in ("pipeline", "reports", "plants/engines"):
        for path in (ROOT / pkg).rglob("*.py"):
            code = _code_only(path.read_text())
            named += [f"{path.relative_to(ROOT)}: {w}" for w in re.findall(r"walker3d|planar", code)]
    assert named == []


def _code_only(text: str) -> str:
    """The code of a module without its docstrings, comments and string constants (what names, not describes)."""
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            node.value = ""
    return ast.unparse(tree)


# ---- the repository's text --------------------------------------------------------------------------------------
def _tracked() -> list[Path]:
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True, check=True).stdout
    return [ROOT / f for f in out.splitlines() if (ROOT / f).is_file()]


TEXT = (".py", ".md", ".yaml", ".yml", ".toml", ".cfg", ".txt", ".csv", ".cff", "")
# a record of its own history, where dates and versions belong
HISTORY = ("docs/journal/", "CHANGELOG.md", "CITATION.cff")
WORK_LOG = [
    (re.compile(r"\bsessions?\b(?!['\"]\))", re.I), "a session of work"),
    (re.compile(r"\bissues? #?\d+", re.I), "an issue number"),
    (re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b"), "a date"),
    (re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)(?:[0-9a-f]{7,12}|[0-9a-f]{40})\b"), "a commit hash"),
]


def work_log_findings(files: list[Path]) -> list[str]:
    found = []
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        if path.suffix not in TEXT or rel.startswith(HISTORY) or rel == "tests/test_layout.py":
            continue
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            for pattern, what in WORK_LOG:
                if pattern.search(line):
                    found.append(f"{rel}:{n}: {what}: {line.strip()[:100]}")
    return found


def test_the_repository_speaks_to_users_not_as_a_work_log():
    """No sessions, issue numbers, dates or commit hashes in the code, configs or docs (the journal and the
    changelog keep the history)."""
    assert work_log_findings(_tracked()) == []


def test_the_work_log_check_finds_what_it_looks_for(tmp_path, monkeypatch):
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    bad = tmp_path / "notes.md"
    bad.write_text("found in session 31 (issue 5) on 2026-12-23 at 482a0a9\nfine: a key 2f049deaf280977e\n")
    assert [f.split(": ")[1] for f in work_log_findings([bad])] == [
        "a session of work",
        "an issue number",
        "a date",
        "a commit hash",
    ]


def test_no_link_leaves_the_repository():
    """Markdown links and the reports' references point inside the checkout (the papers' URLs and DOIs are fine)."""
    out = []
    for path in _tracked():
        rel = path.relative_to(ROOT).as_posix()
        if path.suffix not in (".md", ".py", ".yaml") or rel == "tests/test_layout.py":
            continue
        text = path.read_text(errors="replace")
        if "../shared" in text:
            out.append(f"{rel}: ../shared")
        if path.suffix == ".md":
            for target in re.findall(r"\]\(([^)#\s]+)", text):
                if re.match(r"[a-z]+://|mailto:", target):
                    continue
                if not (path.parent / target).resolve().is_relative_to(ROOT) or not (path.parent / target).exists():
                    out.append(f"{rel}: {target}")
    assert out == []


def test_the_readme_is_a_front_door():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 260, len(lines)
    long = [n for n, line in enumerate(lines, 1) if len(line) > 100 and not line.startswith("|")]
    assert long == []


@pytest.mark.parametrize("name", ["LICENSE", "CITATION.cff", "CHANGELOG.md"])
def test_the_project_files_exist(name):
    assert (ROOT / name).is_file()


def test_the_configuration_reference_is_the_schemas():
    """docs/configuration.md is what ``python -m pipeline.describe`` writes from the schemas: regenerate it when a
    field changes."""
    from pipeline.describe import reference

    assert (ROOT / "docs" / "configuration.md").read_text() == reference()
