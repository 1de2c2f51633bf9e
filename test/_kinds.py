"""What a test does, found from its code, and checked while it runs.

Two markers sort the suite: ``ros`` (the test starts rclpy, in this process
or in a child) and ``process`` (it starts a child process: a ``crane-twin``
run, a worker pool, an interpreter). ``make test-fast`` runs what has
neither. Nobody writes these markers by hand:

- **At collection** each test's code is read (its function, the fixtures it
  requests and, transitively, the functions of the test modules they call)
  for what starts ROS or a process: ``rclpy`` itself, ``subprocess``,
  ``sys.executable``, ``multiprocessing``, the product's process-starting
  modules (the node processes, the study runner and executors), and
  ``crane_twin.cli.main([...])`` of a command that starts processes.
- **While it runs** an audit hook (:func:`sys.addaudithook`) sees every
  ``subprocess.Popen``, fork and spawn, and a wrapper sees every
  ``rclpy.Context.init``. A test that was not marked but does one of them
  fails with a message naming what it started, so the reading above cannot
  silently put a process-starting test into the fast loop.
"""
from __future__ import annotations

import ast
import functools
import importlib.util
import inspect
import os
import sys
import textwrap
import types

import pytest

#: Where to log each test's markers and what it started (a file path), for checking the reading.
_LOG = os.environ.get("CRANE_TWIN_TEST_KINDS_LOG", "")

#: Commands of ``crane-twin`` that start child processes (ROS nodes or
#: worker pools); ``simulate``, ``analyze``, ``cases`` and ``urdf`` do not.
PROCESS_COMMANDS = {"run": "ros", "replay": "ros", "study": "ros", "sweep": "process", "optimize": "process"}
#: Product modules whose functions start node processes.
ROS_RUNNERS = ("crane_twin.cli.run", "crane_twin.cli.replay", "crane_twin.study.runner")
#: Modules whose functions start child processes.
PROCESS_MODULES = ("subprocess", "multiprocessing", "concurrent.futures", "crane_twin.runtime.executor",
                   "crane_twin.design.sweep", "crane_twin.design.optimize", "dask", "distributed")
#: rclpy's modules that make a participant (messages, QoS and serialization do not).
RCLPY_STARTERS = ("rclpy.node", "rclpy.executors", "rclpy.context")
#: ``rclpy.<name>`` that starts ROS.
RCLPY_CALLS = {"init", "Context", "create_node", "spin", "spin_once", "spin_until_future_complete"}
#: Bare names that start processes wherever they come from.
PROCESS_NAMES = {"Popen", "check_output", "ProcessPoolExecutor", "executable"}

KINDS = ("ros", "process")


def _within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


@functools.cache
def _module_kind(name: str) -> str | None:
    """``ros`` for a module that starts nodes or defines one, ``process`` for one that starts processes."""
    if _within(name, ROS_RUNNERS) or _within(name, RCLPY_STARTERS):
        return "ros"
    if _within(name, PROCESS_MODULES):
        return "process"
    if name.startswith("crane_twin."):
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            return None
        if spec is not None and spec.origin and spec.origin.endswith(".py"):
            with open(spec.origin, encoding="utf-8") as f:
                source = f.read()
            if "from rclpy.node import" in source or "rclpy.init(" in source:
                return "ros"
    return None


def _object_kind(obj) -> str | None:
    """The kind of a module, class or function of the product or the standard library."""
    if isinstance(obj, types.ModuleType):
        return _module_kind(obj.__name__)
    module = getattr(obj, "__module__", None)
    return _module_kind(module) if isinstance(module, str) else None


def _is_test_code(func) -> bool:
    module = getattr(func, "__module__", "") or ""
    return module.startswith(("test_", "conftest", "test.")) or module in ("conftest", "_kinds")


class _Reader:
    """Reads functions once each, transitively through the test modules' own functions."""

    def __init__(self):
        self._seen: dict[object, set[str]] = {}

    def kinds(self, func) -> set[str]:
        func = inspect.unwrap(func)
        code = getattr(func, "__code__", None)
        if code is None:
            return set()
        if code in self._seen:
            return self._seen[code]
        self._seen[code] = set()  # recursion guard
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
        except (OSError, TypeError, SyntaxError):
            return set()
        found: set[str] = set()
        names = getattr(func, "__globals__", {})
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for m in mods:
                    if (k := _module_kind(m)) is not None:
                        found.add(k)
            elif isinstance(node, ast.Name):
                found |= self._name_kinds(node.id, names)
            elif isinstance(node, ast.Attribute) and node.attr in PROCESS_NAMES:
                found.add("process")
            elif (isinstance(node, ast.Attribute) and node.attr in RCLPY_CALLS
                  and isinstance(node.value, ast.Name) and node.value.id == "rclpy"):
                found.add("ros")
            elif isinstance(node, ast.Call):
                kind = _cli_call_kinds(node, names)
                if kind is None:  # main(argv) with argv built elsewhere: the commands named around it
                    found |= {PROCESS_COMMANDS[w] for w in self.command_words(func, tree)}
                else:
                    found |= kind
        self._seen[code] = found
        return found

    def command_words(self, func, tree) -> set[str]:
        """Process-starting commands named in ``func`` or in the test functions it calls.

        A command is a string constant that starts a list (``["run", ...]``)
        or is a call's first argument (``_argv("run", out)``).
        """
        words = _first_words(tree)
        names = getattr(func, "__globals__", {})
        for node in ast.walk(tree):
            obj = names.get(node.id) if isinstance(node, ast.Name) else None
            if inspect.isfunction(obj) and _is_test_code(obj) and obj is not func:
                try:
                    words |= _first_words(ast.parse(textwrap.dedent(inspect.getsource(obj))))
                except (OSError, TypeError, SyntaxError):
                    pass
        return words

    def _name_kinds(self, name: str, names: dict) -> set[str]:
        if name in PROCESS_NAMES:
            return {"process"}
        obj = names.get(name)
        if obj is None:
            return set()
        kind = _object_kind(obj)
        if kind is not None:
            return {kind}
        if inspect.isfunction(obj) and _is_test_code(obj):
            return self.kinds(obj)
        if inspect.isclass(obj) and _is_test_code(obj):
            found = set()
            for member in vars(obj).values():
                if inspect.isfunction(member):
                    found |= self.kinds(member)
            return found
        return set()


def _first_words(tree) -> set[str]:
    found = set()
    for node in ast.walk(tree):
        first = None
        if isinstance(node, (ast.List, ast.Tuple)) and node.elts:
            first = node.elts[0]
        elif isinstance(node, ast.Call) and node.args:
            first = node.args[0]
        if isinstance(first, ast.Constant) and first.value in PROCESS_COMMANDS:
            found.add(first.value)
    return found


def _cli_call_kinds(call: ast.Call, names: dict) -> set[str] | None:
    """``main(["run", ...])`` (``crane_twin.cli.main`` under any name): the kind of the command it runs.

    ``None`` for a CLI call whose arguments are not a literal list (the caller looks around it).
    """
    func = call.func
    name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""
    target = names.get(name) if isinstance(func, ast.Name) else None
    is_cli = name == "main" or (getattr(target, "__module__", None) == "crane_twin.cli"
                                and getattr(target, "__name__", None) == "main")
    if not is_cli or not call.args:
        return set()
    if not isinstance(call.args[0], (ast.List, ast.Tuple)):
        return None
    elts = call.args[0].elts
    if not elts or not isinstance(elts[0], ast.Constant) or elts[0].value not in PROCESS_COMMANDS:
        return set()
    words = {e.value for e in elts if isinstance(e, ast.Constant)}
    if elts[0].value == "study" and "--in-process" in words:
        return set() if ("--jobs" in words and "1" in words) else {"process"}
    return {PROCESS_COMMANDS[elts[0].value]}


def classify(item, reader: _Reader) -> set[str]:
    """The kinds of one collected test: its function's, and its fixtures'."""
    found = set(reader.kinds(item.function)) if hasattr(item, "function") else set()
    info = getattr(item, "_fixtureinfo", None)
    for name in (info.names_closure if info else ()):
        for fixturedef in info.name2fixturedefs.get(name, ()):
            if _is_test_code(fixturedef.func):
                found |= reader.kinds(fixturedef.func)
    return found


# ---------------------------------------------------------------- the runtime check
_started: list[str] = []
_SPAWN_EVENTS = ("subprocess.Popen", "os.fork", "os.forkpty", "os.posix_spawn", "os.spawn", "os.exec")


def _audit(event, args, _events=_SPAWN_EVENTS, _log=_started):
    # Bound as defaults: audit hooks still run while the interpreter tears module globals down.
    if event in _events:
        what = args[1] if event == "subprocess.Popen" and len(args) > 1 else args[0] if args else ""
        _log.append(f"{event} {str(what)[:120]}")


def _watch_context_class(module):
    """Record every rclpy context initialisation (a DDS participant)."""
    init = module.Context.init

    def watched(self, *args, **kwargs):
        _started.append("rclpy.Context.init")
        return init(self, *args, **kwargs)

    module.Context.init = watched


class _RclpyWatch:
    """A meta-path finder that wraps ``rclpy.context`` when, and only if, a test imports it."""

    def find_spec(self, name, path=None, target=None):
        if name != "rclpy.context":
            return None
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            if finder is self or find is None:
                continue
            spec = find(name, path, target)
            if spec is not None:
                break
        else:
            return None
        exec_module = spec.loader.exec_module

        def exec_and_watch(module):
            exec_module(module)
            _watch_context_class(module)

        spec.loader.exec_module = exec_and_watch
        return spec


def _wrap_spawnv():
    """multiprocessing's forkserver starts through a call that raises no audit event."""
    import multiprocessing.util
    spawnv = multiprocessing.util.spawnv_passfds
    if getattr(spawnv, "_crane_twin_watched", False):
        return

    def watched(path, args, passfds):
        _started.append(f"multiprocessing spawn {path}")
        return spawnv(path, args, passfds)

    watched._crane_twin_watched = True
    multiprocessing.util.spawnv_passfds = watched


def pytest_configure(config):
    for kind, text in (("ros", "starts rclpy (in this process or a child); set automatically"),
                       ("process", "starts a child process; set automatically")):
        config.addinivalue_line("markers", f"{kind}: {text}")
    sys.addaudithook(_audit)
    _wrap_spawnv()
    if "rclpy.context" in sys.modules:
        _watch_context_class(sys.modules["rclpy.context"])
    else:
        sys.meta_path.insert(0, _RclpyWatch())


def pytest_collection_modifyitems(session, config, items):
    reader = _Reader()
    for item in items:
        kinds = classify(item, reader)
        if "ros" in kinds:
            kinds.add("process")  # every ROS test here starts node processes or a participant
        for kind in sorted(kinds):
            item.add_marker(kind)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _started.clear()
    try:
        return (yield)
    finally:
        started, _started[:] = list(_started), []
        marked = {m.name for m in item.iter_markers() if m.name in KINDS}
        if _LOG:
            with open(_LOG, "a") as log:
                log.write(f"{item.nodeid}\t{','.join(sorted(marked))}\t{'; '.join(started)[:300]}\n")
        if started and not marked:
            item.ihook.pytest_runtest_logreport(report=_unmarked_report(item, started))


def _unmarked_report(item, started):
    """A failure report for a test that started something its code did not show."""
    return pytest.TestReport(item.nodeid, item.location, {}, "failed",
                      f"{item.nodeid} started {started[0]!r} ({len(started)} in all) but its code was read "
                      "as starting no process: extend test/_kinds.py so it is marked", "teardown", [])
