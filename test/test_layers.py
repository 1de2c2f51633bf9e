"""The package's layers, kept by contract: no import cycle, numerics without ROS.

grimp reads every import of every module, those inside functions included,
so an import moved into a function to dodge a cycle still counts here.
"""
import grimp
import pytest

#: Top-level packages and modules, highest layer first: each may import only
#: those below it (an entry of several names is one layer, its members
#: independent of each other).
LAYERS = [
    ("cli",),
    ("nodes",),
    ("view",),
    ("study",),
    ("design",),
    ("runtime",),
    ("report",),
    ("fatigue",),
    ("robot", "bag"),
    ("comfort",),
    ("model",),
    ("cycle",),
    ("drives",),
    ("setpoints",),
    ("kernels",),
    ("outputs", "cases", "safeyaml", "stop", "share"),
    ("errors", "constants"),
]
#: Packages that must run without a ROS install.
ROS_FREE = ("model", "comfort", "bag", "report", "design", "study", "robot", "runtime", "fatigue",
            "cycle", "drives", "setpoints", "kernels", "outputs", "cases", "stop", "constants", "share")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("crane_twin", include_external_packages=True)


def _top(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "crane_twin" else None


def _edges(graph) -> dict[tuple[str, str], str]:
    """(importer, imported) top-level names -> one module-level import that makes the edge."""
    edges = {}
    for module in graph.modules:
        a = _top(module)
        if a is None:
            continue
        for imported in graph.find_modules_directly_imported_by(module):
            b = _top(imported)
            if b is not None and b != a:
                edges.setdefault((a, b), f"{module} -> {imported}")
    return edges


def test_no_import_cycle_between_top_level_packages(graph):
    edges = _edges(graph)
    names = sorted({a for a, _ in edges} | {b for _, b in edges})
    reach = {n: {b for a, b in edges if a == n} for n in names}
    changed = True
    while changed:  # transitive closure; a dozen names
        changed = False
        for n in names:
            more = set().union(*(reach[m] for m in reach[n])) - reach[n]
            if more:
                reach[n] |= more
                changed = True
    cycles = sorted({tuple(sorted((a, b))) for a in names for b in reach[a] if a in reach[b] and a != b})
    assert not cycles, "import cycles between top-level packages: " + "; ".join(
        f"{a} <-> {b} ({edges.get((a, b), 'via others')} / {edges.get((b, a), 'via others')})" for a, b in cycles)


def test_every_import_points_down_the_layers(graph):
    rank = {name: i for i, layer in enumerate(LAYERS) for name in layer}
    edges = _edges(graph)
    unknown = sorted({n for pair in edges for n in pair if n not in rank})
    assert not unknown, f"top-level packages missing from LAYERS in {__file__}: {unknown}"
    upward = [why for (a, b), why in sorted(edges.items()) if rank[b] <= rank[a]]
    assert not upward, "imports that do not point down the layers:\n" + "\n".join(upward)


@pytest.mark.parametrize("package", ROS_FREE)
def test_numerics_never_import_ros(graph, package):
    name = f"crane_twin.{package}"
    if name not in graph.modules:
        pytest.skip(f"{name} does not exist")
    for ros in ("rclpy", "rosidl_runtime_py", "sensor_msgs", "std_msgs", "geometry_msgs"):
        if ros in graph.modules:
            chain = graph.find_shortest_chain(importer=name, imported=ros, as_packages=True)
            assert chain is None, f"{package} imports {ros}: {' -> '.join(chain)}"
