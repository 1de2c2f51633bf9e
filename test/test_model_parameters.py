"""Validation of config/crane.yaml."""
import copy

import pytest
import yaml

from crane_twin.errors import ConfigError
from crane_twin.model.parameters import default_config_path, load_parameters, parameters_from_dict


@pytest.fixture(scope="module")
def raw():
    return yaml.safe_load(default_config_path().read_text())


def test_default_config_loads_and_every_leaf_has_an_origin(raw):
    params = load_parameters()
    assert params["seat"]["mass"] == 105.0

    def leaves(node):
        if "value" in node:
            yield node
        else:
            for child in node.values():
                yield from leaves(child)

    for leaf in leaves(raw):
        assert leaf["origin"].startswith(("paper", "estimate", "choice")), leaf


def broken(raw, path, value=None, delete=False, add=None):
    tree = copy.deepcopy(raw)
    node = tree
    parts = path.split(".")
    for part in parts[:-1]:
        node = node[part]
    if delete:
        del node[parts[-1]]
    elif add is not None:
        node[parts[-1]] = add
    else:
        node[parts[-1]]["value"] = value
    return tree


@pytest.mark.parametrize("path, value, words", [
    ("seat.mass", -5.0, ["seat.mass", "range"]),
    ("seat.mass", float("nan"), ["seat.mass", "finite"]),
    ("seat.mass", "heavy", ["seat.mass", "number"]),
    ("base.support_points", [[1.0, 2.0]], ["base.support_points", "shape"]),
    ("links.boom.inertia", [[1, 0, 0], [0, 1, 0], [0, 0, -1]], ["links.boom.inertia", "positive definite"]),
    ("links.boom.inertia", [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], ["links.boom.inertia", "symmetric"]),
    ("friction.reading", "magic", ["friction.reading", "force"]),
    ("cycle.telescope", [9.0, 2.43], ["cycle.telescope", "range"]),
])
def test_bad_values_are_named(raw, path, value, words):
    with pytest.raises(ConfigError) as err:
        parameters_from_dict(broken(raw, path, value))
    for word in words:
        assert word in str(err.value)


def test_missing_and_unknown_keys(raw):
    with pytest.raises(ConfigError, match=r"seat\.mass: missing key"):
        parameters_from_dict(broken(raw, "seat.mass", delete=True))
    with pytest.raises(ConfigError, match=r"seat\.colour: unknown key"):
        parameters_from_dict(broken(raw, "seat.colour", add={"value": 1.0, "unit": "-", "origin": "estimate: x"}))


def test_wrong_unit_is_rejected(raw):
    tree = copy.deepcopy(raw)
    tree["seat"]["mass"]["unit"] = "lb"
    with pytest.raises(ConfigError, match=r"seat\.mass\.unit"):
        parameters_from_dict(tree)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_parameters(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("seat: [unclosed\n")
    with pytest.raises(ConfigError, match="YAML"):
        load_parameters(bad)


def test_other_file_in_same_format(raw, tmp_path):
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(broken(raw, "seat.mass", 120.0)))
    assert load_parameters(path)["seat"]["mass"] == 120.0


def test_to_dict_is_json_able():
    import json

    d = load_parameters().to_dict()
    assert json.loads(json.dumps(d))["seat"]["mass"]["value"] == 105.0


def test_default_config_found_in_installed_share_dir(tmp_path, monkeypatch):
    """Installed (not a source tree): <prefix>/share/crane_twin/config/crane.yaml."""
    import sys

    from crane_twin import share as share_module

    share = tmp_path / "share" / "crane_twin" / "config"
    share.mkdir(parents=True)
    (share / "crane.yaml").write_text(default_config_path().read_text())
    installed = tmp_path / "lib" / "site-packages" / "crane_twin" / "share.py"
    monkeypatch.setattr(share_module, "__file__", str(installed))
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    assert default_config_path() == share / "crane.yaml"
    assert load_parameters()["seat"]["mass"] == 105.0


def test_loading_parameters_does_not_load_the_compiled_core():
    """Nodes that only read parameters load neither the compiled core nor numba (which the product never uses)."""
    import subprocess
    import sys

    code = ("import sys; from crane_twin.model import load_parameters; load_parameters(); "
            "print('numba' in sys.modules, 'crane_twin._core' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
