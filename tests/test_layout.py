"""The package's layout: subpackages by concern, no import cycle, no long module, one CLI convention."""
import ast
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

import seeddem
from conftest import ROOT

PKG = ROOT / "seeddem"
#: each subpackage may import (at module level) only subpackages of lower layers; errors, io and the
#: package constants are below all of them, demo above all
LAYERS = [{"stats", "reports", "geometry"}, {"angle", "runs", "papers"}, {"calibration", "gap"},
          {"lift", "metering"}, {"bench"}]
MAX_LINES = 610


def modules():
    out = []
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append((".".join(parts), p))
    return out


def top_level_imports(path):
    """The seeddem modules a file imports when it is imported (not those imported inside functions)."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("seeddem"):
            assert node.level == 0, f"{path}: relative import"
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("seeddem"))
    return out


def subpackage(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and (PKG / parts[1]).is_dir() else None


def test_every_module_imports_alone_in_a_fresh_interpreter():
    """An import cycle shows as an ImportError only for some entry points: so every module is imported first."""
    def load(name):
        p = subprocess.run([sys.executable, "-c", f"import {name}"], cwd=ROOT, capture_output=True, text=True,
                           timeout=120)
        return name, p.returncode, p.stderr.strip().splitlines()[-1:] if p.returncode else []
    names = [m for m, _ in modules()]
    assert len(names) > 50
    with ThreadPoolExecutor(2) as ex:
        failed = [r for r in ex.map(load, names) if r[1]]
    assert not failed, failed


def test_the_subpackages_form_layers_without_a_cycle():
    mods = dict(modules())
    layer = {pkg: i for i, group in enumerate(LAYERS) for pkg in group}
    assert set(layer) == {p.name for p in PKG.iterdir() if (p / "__init__.py").exists()}, \
        "a subpackage without a layer (or a layer without its subpackage)"
    wrong = []
    for name, path in mods.items():
        src = subpackage(name)
        if src is None:
            continue
        for target in top_level_imports(path):
            dst = subpackage(target)
            if dst and dst != src and layer[dst] >= layer[src]:
                wrong.append(f"{name} -> {target}")
    assert not wrong, wrong


def test_only_the_foundations_sit_at_the_top_level():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert top == ["__init__.py", "demo.py", "errors.py", "io.py"]


def test_no_module_is_long():
    long = {m: n for m, p in modules() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_every_make_target_calls_a_module_with_main():
    """One entry-point convention: `python -m seeddem.<subpackage>.<tool>` and a main(argv=None)."""
    called = set(re.findall(r"-m (seeddem[\w.]*)", (ROOT / "Makefile").read_text()))
    assert len(called) > 15
    mods = dict(modules())
    for name in called:
        assert name in mods, f"the Makefile calls {name}, which does not exist"
        tree = ast.parse(mods[name].read_text())
        mains = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "main"]
        assert mains and [a.arg for a in mains[0].args.args] == ["argv"], f"{name}: no main(argv=None)"
        assert name == "seeddem.demo" or subpackage(name), f"{name}: a tool outside a subpackage"


def test_the_public_api_resolves_lazily():
    p = subprocess.run([sys.executable, "-c", (
        "import sys, seeddem\n"
        "assert not [m for m in sys.modules if m.startswith('seeddem.')], 'import seeddem pulled in subpackages'\n"
        "for n in seeddem.API: assert callable(getattr(seeddem, n)), n\n"
        "print(len(seeddem.API))")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert int(p.stdout) >= 15
    import seeddem
    with pytest.raises(AttributeError):
        seeddem.no_such_thing


def test_the_docs_name_only_modules_and_files_that_exist():
    """After a move, a guide that still says `seeddem/old.py` or `python -m seeddem.old` misleads a user."""
    mods = dict(modules())
    docs = [ROOT / "README.md", ROOT / "Makefile", *sorted((ROOT / "docs").rglob("*.md")),
            *sorted((ROOT / "designs").rglob("*.toml"))]
    missing = []
    for doc in docs:
        text = doc.read_text()
        for path in set(re.findall(r"\bseeddem/[\w/]+\.py\b", text)):
            if not (ROOT / path).exists():
                missing.append(f"{doc.name}: {path}")
        for dotted in set(re.findall(r"\bseeddem(?:\.\w+)+(?!\w|/\d|\.\w)", text)):
            parts = dotted.split(".")
            if len(parts) == 2 and parts[1] in seeddem.__all__ + ["API"]:
                continue
            if not any(".".join(parts[:k]) in mods for k in range(2, len(parts) + 1)) or \
                    (len(parts) > 1 and ".".join(parts[:2]) not in mods):
                missing.append(f"{doc.name}: {dotted}")
    assert not missing, missing


def test_every_runnable_module_has_main_argv():
    runnable = [(m, p) for m, p in modules() if "__name__ == \"__main__\"" in p.read_text()
                or "__name__ == '__main__'" in p.read_text()]
    assert len(runnable) > 20
    for name, path in runnable:
        tree = ast.parse(path.read_text())
        mains = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "main"]
        assert mains and [a.arg for a in mains[0].args.args] == ["argv"], f"{name}: no main(argv=None)"
