"""The co-simulation engine knows nothing about quadrotors: importing every engine
module in a fresh interpreter loads neither the study front ends (``studies``) nor
the mathematics package (``astftsmc``)."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENGINE = ("system", "scenario", "ssp", "master", "slave", "recording", "stepper",
          "archive", "container", "api", "timegrid", "cli", "errors", "exchange",
          "dependencies", "algorithm.fixed_step", "algorithm.real_time",
          "algorithm.step_control", "loops")


def test_engine_imports_no_study_code():
    script = ("import json, sys\n"
              + "".join(f"import orchestrator.{m}\n" for m in ENGINE)
              + "print(json.dumps(sorted(sys.modules)))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    assert "orchestrator.master" in loaded          # the check sees what it imports
    leaked = [m for m in loaded if m.split(".")[0] in ("studies", "astftsmc")]
    assert leaked == []


def test_archive_does_not_import_scenario():
    """No import circle archive <-> scenario: the archive checks import the shared
    exceptions (orchestrator.errors), not the scenario loader that uses them."""
    script = ("import json, sys\nimport orchestrator.archive\n"
              "print(json.dumps(sorted(sys.modules)))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    assert "orchestrator.archive" in loaded and "orchestrator.errors" in loaded
    assert "orchestrator.scenario" not in loaded


def test_command_line_still_has_the_study_commands():
    """``python -m orchestrator`` adds the study's sub-commands through its front
    ends: they are in its parser (built here) though no engine module imports them."""
    from orchestrator.cli import build_parser
    parser = build_parser("prog")
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"run", "describe", "reference", "compare", "reproduce", "tune"} <= \
        set(sub.choices)


def _imports(path, package):
    """The modules of ``package`` that the file imports, at its top or inside a
    function (``from .x import``, ``from package.x import``, ``import package.x``)."""
    import ast
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1 and node.module:
                found.add(node.module.split(".")[0])
            elif node.level == 1:
                found.update(a.name for a in node.names)
            elif node.module and node.module.startswith(package + "."):
                found.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[1] for a in node.names
                         if a.name.startswith(package + "."))
    return found


def test_the_study_modules_import_no_circle():
    """No module of studies/ imports, directly or through others (also inside a
    function), one that imports it back: each concept depends one way."""
    folder = ROOT / "studies"
    graph = {p.stem: _imports(p, "studies") & {q.stem for q in folder.glob("*.py")}
             for p in folder.glob("*.py")}
    assert graph["campaign"] and "study" in graph     # the check sees the imports

    def reach(start):
        seen, todo = set(), [start]
        while todo:
            for nxt in graph[todo.pop()] - seen:
                seen.add(nxt)
                todo.append(nxt)
        return seen
    circles = sorted(m for m in graph if m in reach(m))
    assert circles == []


def test_every_product_function_is_under_80_lines():
    """Every function of the product's packages (not the tests' nor the bench's)."""
    import ast
    files = [ROOT / "build_fmus.py"] + [
        f for package in ("astftsmc", "fmus", "orchestrator", "studies")
        for f in sorted((ROOT / package).rglob("*.py"))]
    long = [(str(f.relative_to(ROOT)), n.name, n.end_lineno - n.lineno + 1) for f in files
            for n in ast.walk(ast.parse(f.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 >= 80]
    assert long == []


def test_the_suites_subprocesses_import_this_checkout(tmp_path):
    """A command-line run or job of the suite imports the packages of the checkout
    under test, not another copy on the path or installed (here a decoy folder after
    the run's own path, as another checkout would be), from whatever folder it runs
    in (tests/conftest.py)."""
    decoy = tmp_path / "elsewhere"
    for package in ("orchestrator", "astftsmc", "studies", "fmus"):
        (decoy / package).mkdir(parents=True)
        (decoy / package / "__init__.py").write_text("")
    path = os.environ.get("PYTHONPATH", "")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (path, str(decoy)) if p))
    script = ("import orchestrator, astftsmc, studies, fmus\n"
              "for m in (orchestrator, astftsmc, studies, fmus): print(m.__file__)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    files = [Path(f) for f in done.stdout.split()]
    assert len(files) == 4 and all(f.is_relative_to(ROOT) for f in files), files
