"""The shape of the code base, enforced by an AST walk over pipeline/, theory/ (and tests/).

Modules are named by their dotted path from the repository root
(``pipeline/waves/detect.py`` is ``pipeline.waves.detect``, a package is named by
its ``__init__.py``). An *import* is every ``import`` and ``from ... import``
statement anywhere in a module — at module level or inside a function — except
those under ``if TYPE_CHECKING:`` (never executed). Relative imports are
resolved against the importing module's package. ``from P import x`` imports the
module ``P.x`` when that is a module of the tree, else the name ``x`` of ``P``.

The rules:

1. **theory is independent**: no module of ``theory`` imports ``pipeline`` (or any
   module under it).
2. **science does not schedule or present**: no module of ``pipeline.masks``,
   ``pipeline.spacetime``, ``pipeline.waves``, ``pipeline.slip`` or ``pipeline.link``
   (each a module or a package, with all its submodules) imports ``pipeline.parallel``,
   ``pipeline.job``, ``pipeline.analysis``, ``pipeline.figures``, ``pipeline.report``
   or ``pipeline.cli`` (or their submodules).
3. **report does not import the job**: no module of ``pipeline.report`` imports
   ``pipeline.job`` or ``pipeline.analysis`` (or their submodules).
4. **no private imports**: a *private* name is one starting with ``_`` that is not
   a dunder (``__version__``); a *private module* is a module whose own name is
   private (``pipeline/waves/_kernels.py``). Targets are the modules of
   ``pipeline`` and ``theory``. A module must not

   a. import a private name from another module (``from theory.params import _finite``),
   b. read a private attribute of an imported module (``existence._betas(...)``,
      ``pipeline.waves._x``), or
   c. import a private module ``P._m`` (or anything from it, or reach it as an
      attribute) unless the importer is inside the package ``P`` — ``P`` itself or
      a module whose name starts with ``P.``, at any depth: every module under
      ``pipeline/waves/`` may import ``pipeline.waves._m``; ``pipeline.masks`` may
      not. (For ``pipeline._stats`` the package is ``pipeline``: every module of
      the package may use it, no test may, except its own unit test below.)

   The same rules hold for tests/ importing pipeline and theory, with two
   exceptions: modules under ``tests/reference/`` (scalar oracles that must
   reproduce an internal formula), and the unit test of a private module, which
   mirrors it (``tests/pipeline/test__stats.py`` may import the public names
   of ``pipeline._stats``, but not its private ones). Test helpers in tests/
   (``_fake_measurement``) are not targets.
5. **no import cycles** among the modules of pipeline and theory, counting
   function-local imports. An edge between a package and one of its own
   submodules (a package ``__init__`` re-exporting its children, or a child
   importing its package) is not followed: Python initialises a package before
   its children, so such a pair alone is not a cycle (the same convention as
   ``/work/shared/tools/house_check.py``).

Each rule is checked on the real tree and, so that it can fail, on a synthetic
tree in ``tmp_path`` that breaks it.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pipeline", "theory")
SCIENCE = ("masks", "spacetime", "waves", "slip", "link")
NOT_FOR_SCIENCE = ("parallel", "job", "analysis", "figures", "report", "cli")
NOT_FOR_REPORT = ("job", "analysis")


@dataclass
class Module:
    name: str
    path: Path
    is_package: bool
    tree: ast.Module
    imports: list = field(default_factory=list)  # (lineno, target module, imported names or None)


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _parse(root: Path, base: str) -> dict[str, Module]:
    mods = {}
    for path in sorted((root / base).rglob("*.py")):
        name = _module_name(root, path)
        mods[name] = Module(name, path, path.name == "__init__.py",
                            ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
    return mods


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (never executed)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            t = node.test
            name = t.id if isinstance(t, ast.Name) else t.attr if isinstance(t, ast.Attribute) else None
            if name == "TYPE_CHECKING":
                skip |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return skip


def _resolve(mod: Module, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    parts = mod.name.split(".")
    pkg = parts if mod.is_package else parts[:-1]
    pkg = pkg[:len(pkg) - (node.level - 1)]
    return ".".join(pkg + ([node.module] if node.module else []))


def _collect_imports(mod: Module, known: set[str]) -> None:
    skip = _type_checking_nodes(mod.tree)
    for node in ast.walk(mod.tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                mod.imports.append((node.lineno, a.name, None))
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(mod, node)
            rest = []
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in known:
                    mod.imports.append((node.lineno, sub, None))  # a submodule, imported as a module
                else:
                    rest.append(a.name)
            if rest:
                mod.imports.append((node.lineno, base, tuple(rest)))


def scan(root: Path, bases=PACKAGES) -> dict[str, Module]:
    """The modules under ``root/<base>`` for each base, with their imports resolved."""
    mods = {}
    for base in bases:
        if (root / base).is_dir():
            mods.update(_parse(root, base))
    known = set(mods)
    for m in mods.values():
        _collect_imports(m, known)
    return mods


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _where(root: Path, mod: Module, lineno: int) -> str:
    return f"{mod.path.relative_to(root)}:{lineno}"


# --------------------------------------------------------------------------- rules 1-3: layers
def layer_violations(root: Path, mods: dict[str, Module], importers: tuple[str, ...],
                     forbidden: tuple[str, ...]) -> list[str]:
    """``file:line: importer imports target`` for every import of ``forbidden`` by ``importers`` (prefixes)."""
    out = []
    for m in mods.values():
        if not any(_within(m.name, p) for p in importers):
            continue
        for lineno, target, _ in m.imports:
            if any(_within(target, f) for f in forbidden):
                out.append(f"{_where(root, m, lineno)}: {m.name} imports {target}")
    return out


def theory_violations(root, mods):
    return layer_violations(root, mods, ("theory",), ("pipeline",))


def science_violations(root, mods):
    return layer_violations(root, mods, tuple(f"pipeline.{s}" for s in SCIENCE),
                            tuple(f"pipeline.{f}" for f in NOT_FOR_SCIENCE))


def report_violations(root, mods):
    return layer_violations(root, mods, ("pipeline.report",), tuple(f"pipeline.{f}" for f in NOT_FOR_REPORT))


# --------------------------------------------------------------------------- rule 4: private names
def _private_module(target: str) -> str | None:
    """The innermost private module on the dotted path ``target`` (``a._b.c`` -> ``a._b``), or None."""
    parts = target.split(".")
    for i in range(len(parts) - 1, -1, -1):
        if _is_private(parts[i]):
            return ".".join(parts[:i + 1])
    return None


def _mirror_test_of(path: Path, root: Path) -> str | None:
    """The module a test file mirrors (tests/pipeline/test__stats.py -> pipeline._stats), or None."""
    rel = path.relative_to(root / "tests")
    if not rel.name.startswith("test_"):
        return None
    return ".".join(list(rel.parent.parts) + [rel.stem[len("test_"):]])


def _module_aliases(mod: Module, targets: set[str]) -> dict[str, str]:
    """Local names bound to project modules by the imports of ``mod`` (``ex`` -> ``theory.existence``)."""
    aliases = {}
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.asname and a.name in targets:
                    aliases[a.asname] = a.name
                elif not a.asname and a.name.split(".")[0] in targets:
                    aliases[a.name.split(".")[0]] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(mod, node)
            for a in node.names:
                if f"{base}.{a.name}" in targets:
                    aliases[a.asname or a.name] = f"{base}.{a.name}"
    return aliases


def _dotted(node: ast.AST) -> list[str] | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return [node.id] + parts[::-1]
    return None


def _attribute_violations(root, mod, targets):
    aliases = _module_aliases(mod, targets)
    out = []
    for node in ast.walk(mod.tree):
        if not isinstance(node, ast.Attribute):
            continue
        chain = _dotted(node)
        if not chain or chain[0] not in aliases:
            continue
        name = aliases[chain[0]]
        in_tests = mod.path.is_relative_to(root / "tests")
        for part in chain[1:]:
            sub = f"{name}.{part}"
            helper = sub in targets and _within(mod.name, name) and not in_tests  # rule c: a private module
            if _is_private(part) and name in targets and name != mod.name and not helper:
                out.append(f"{_where(root, mod, node.lineno)}: {mod.name} reads {sub}")
                break
            name = sub
    return sorted(set(out))


def private_violations(root: Path, mods: dict[str, Module], importers: dict[str, Module] | None = None) -> list[str]:
    """Rule 4 for ``importers`` (default ``mods``), whose targets are the modules ``mods``."""
    targets = set(mods)
    out = []
    for m in (mods if importers is None else importers).values():
        in_tests = m.path.is_relative_to(root / "tests")
        if in_tests and m.path.is_relative_to(root / "tests" / "reference"):
            continue
        mirrored = _mirror_test_of(m.path, root) if in_tests else None
        for lineno, target, names in m.imports:
            if target.split(".")[0] not in PACKAGES:
                continue
            where = _where(root, m, lineno)
            for n in names or ():
                if _is_private(n) and target != m.name:
                    out.append(f"{where}: {m.name} imports {target}.{n}")
            priv = _private_module(target)
            if priv is not None and priv != mirrored:
                package = priv.rsplit(".", 1)[0] if "." in priv else ""
                if not (package and _within(m.name, package) and not in_tests):
                    out.append(f"{where}: {m.name} imports the private module {priv} from outside "
                               f"{package or 'its package'}")
        out += _attribute_violations(root, m, targets)
    return out


# --------------------------------------------------------------------------- rule 5: cycles
def _related(a: str, b: str) -> bool:
    return _within(a, b) or _within(b, a)


def import_cycles(mods: dict[str, Module]) -> list[str]:
    """The cycles closed by a depth-first walk (at least one wherever there is a cycle), as ``a -> b -> a``."""
    graph = {m.name: sorted({t for _, t, _ in m.imports if t in mods and t != m.name and not _related(m.name, t)})
             for m in mods.values()}
    cycles, state = set(), {}

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in graph[u]:
            if state.get(v) == 1:
                cyc = stack[stack.index(v):]
                k = cyc.index(min(cyc))  # one spelling per cycle, whatever node it was entered by
                cycles.add(" -> ".join(cyc[k:] + cyc[:k] + [cyc[k]]))
            elif not state.get(v):
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for name in sorted(graph):
        if not state.get(name):
            visit(name, [])
    return sorted(cycles)


# --------------------------------------------------------------------------- the real tree
@pytest.fixture(scope="module")
def tree():
    return scan(ROOT)


def test_theory_imports_nothing_from_pipeline(tree):
    assert theory_violations(ROOT, tree) == []


def test_science_modules_import_no_scheduling_or_presentation(tree):
    assert science_violations(ROOT, tree) == []


def test_report_does_not_import_the_job(tree):
    assert report_violations(ROOT, tree) == []


def test_no_module_imports_private_names(tree):
    assert private_violations(ROOT, tree) == []


def test_tests_import_no_private_names_of_the_package(tree):
    tests = {m.name: m for m in _parse(ROOT, "tests").values()}
    for m in tests.values():
        _collect_imports(m, set(tree) | set(tests))
    assert private_violations(ROOT, tree, tests) == []


def test_no_import_cycles(tree):
    assert import_cycles(tree) == []


# --------------------------------------------------------------------------- each rule can fail
def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    for base in PACKAGES:
        for d in [root / base, *(p for p in (root / base).rglob("*") if p.is_dir())]:
            if d.is_dir() and not (d / "__init__.py").exists():
                (d / "__init__.py").write_text("", encoding="utf-8")
    return root


def test_theory_rule_fails_on_a_pipeline_import_even_inside_a_function(tmp_path):
    root = _write(tmp_path, {"theory/sif.py": "def f():\n    from pipeline import errors\n",
                             "pipeline/errors.py": ""})
    assert theory_violations(root, scan(root)) == ["theory/sif.py:2: theory.sif imports pipeline.errors"]


@pytest.mark.parametrize("importer, line", [
    ("pipeline/waves/detect.py", "from ..parallel import map_tasks"),   # a module of a science package
    ("pipeline/masks.py", "import pipeline.job"),
    ("pipeline/slip/profile.py", "from pipeline.analysis import run"),
    ("pipeline/link.py", "from pipeline.cli import main"),
    ("pipeline/spacetime.py", "from . import figures"),
    ("pipeline/link.py", "from pipeline.report.html import render"),    # a submodule of a forbidden package
])
def test_science_rule_fails_on_each_forbidden_import(tmp_path, importer, line):
    files = {importer: line + "\n"}
    for f in ("parallel", "job", "analysis", "figures", "cli"):
        files[f"pipeline/{f}.py"] = ""
    files["pipeline/report/html.py"] = ""
    root = _write(tmp_path, files)
    assert len(science_violations(root, scan(root))) == 1


def test_science_rule_allows_other_imports(tmp_path):
    root = _write(tmp_path, {"pipeline/waves/detect.py": "from .. import errors, frequency\nimport numpy\n",
                             "pipeline/errors.py": "", "pipeline/frequency.py": "",
                             "pipeline/measure.py": "from . import parallel, waves\n", "pipeline/parallel.py": ""})
    assert science_violations(root, scan(root)) == []


@pytest.mark.parametrize("line", ["from .job import to_jsonable", "import pipeline.analysis.run"])
def test_report_rule_fails(tmp_path, line):
    root = _write(tmp_path, {"pipeline/report.py": line + "\n", "pipeline/job.py": "",
                             "pipeline/analysis/run.py": ""})
    assert len(report_violations(root, scan(root))) == 1


@pytest.mark.parametrize("importer, text", [
    ("theory/sif.py", "from .params import _finite\n"),                        # a: a private name
    ("theory/sif.py", "from . import existence as ex\nx = ex._betas(1)\n"),     # b: a private attribute
    ("theory/sif.py", "import theory.existence\nx = theory.existence._betas\n"),
    ("pipeline/masks.py", "from .waves._kernels import run\n"),                 # c: outside the package
    ("pipeline/masks.py", "from .waves import _kernels\n"),
    ("theory/sif.py", "from pipeline.waves._kernels import run\n"),
    ("pipeline/waves/detect.py", "from ._kernels import _inner\n"),             # a inside the package
    ("tests/test_x.py", "from pipeline.waves._kernels import run\n"),           # tests are outside
    ("tests/pipeline/waves/test_detect.py", "from pipeline.waves.detect import _fit\n"),
])
def test_private_rule_fails(tmp_path, importer, text):
    files = {"theory/params.py": "", "theory/existence.py": "", "pipeline/waves/_kernels.py": "",
             "pipeline/waves/detect.py": "", "pipeline/masks.py": ""}
    root = _write(tmp_path, files | {importer: text})
    mods = scan(root)
    tests = {}
    if importer.startswith("tests/"):
        tests = {m.name: m for m in _parse(root, "tests").values()}
        for m in tests.values():
            _collect_imports(m, set(mods) | set(tests))
    found = private_violations(root, mods, tests) if tests else private_violations(root, mods)
    assert len(found) == 1, found


@pytest.mark.parametrize("importer, text", [
    ("pipeline/waves/detect.py", "from ._kernels import run\nfrom . import _kernels\n"),  # inside the package
    ("pipeline/waves/sub/deep.py", "from .._kernels import run\n"),
    ("pipeline/waves/detect.py", "import pipeline.waves as w\nx = w._kernels.run\n"),    # reached as attribute
    ("pipeline/__init__.py", "from ._version import __version__\n"),                   # a dunder
    ("tests/reference/oracle.py", "from pipeline.waves._kernels import _inner\n"),     # the oracles
    ("tests/pipeline/waves/test__kernels.py", "from pipeline.waves._kernels import run\n"),  # its unit test
    ("tests/test_x.py", "import _fake_measurement\nx = _fake_measurement._helper\n"),   # a test helper
])
def test_private_rule_allows(tmp_path, importer, text):
    root = _write(tmp_path, {importer: text, "pipeline/waves/_kernels.py": "", "pipeline/_version.py": "",
                             "tests/_fake_measurement.py": ""})
    mods = scan(root)
    tests = {m.name: m for m in _parse(root, "tests").values()}
    for m in tests.values():
        _collect_imports(m, set(mods) | set(tests))
    assert private_violations(root, mods) + private_violations(root, mods, tests) == []


def test_cycle_rule_fails_on_a_function_local_import(tmp_path):
    root = _write(tmp_path, {"theory/existence.py": "from .verdict import classify\n",
                             "theory/verdict.py": "def classify():\n    from . import existence\n"})
    assert import_cycles(scan(root)) == ["theory.existence -> theory.verdict -> theory.existence"]


def test_cycle_rule_finds_a_long_cycle_and_ignores_package_faces(tmp_path):
    root = _write(tmp_path, {"pipeline/a.py": "from . import b\n", "pipeline/b.py": "from .c import x\n",
                             "pipeline/c.py": "import pipeline.a\n",
                             "pipeline/waves/__init__.py": "from .detect import detect_waves\n",
                             "pipeline/waves/detect.py": "from . import types\nfrom pipeline.waves import settings\n",
                             "pipeline/waves/types.py": "", "pipeline/waves/settings.py": "",
                             "pipeline/e.py": "if TYPE_CHECKING:\n    from . import f\n",
                             "pipeline/f.py": "from . import e\n"})
    assert import_cycles(scan(root)) == ["pipeline.a -> pipeline.b -> pipeline.c -> pipeline.a"]
