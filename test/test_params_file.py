"""The one parameters-file reader (dobc_ros.core.params_file) against rcl itself.

The reference is what a node started with ``--ros-args --params-file FILE``
receives: an rclpy node created in-process with those arguments, whose
parameter overrides rcl_yaml_param_parser parsed and rclpy matched to the
node's fully qualified name (declared from the overrides and read back with
``get_parameters_by_prefix``). No DDS traffic is needed (one context, nodes
created and destroyed, nothing discovered).

rclpy also has ``rclpy.parameter.parameter_dict_from_yaml_file`` (what
``ros2 param load`` uses). It is not rcl: it reads the file with PyYAML's
YAML 1.1 typing (``5e-4`` is a string) and applies only the ``/**`` section
and the exact node name, not ``/**/name`` or ``/*/name``. It is compared with
ours on the files it does read as rcl does (sections keyed by ``/**`` and full
node names), and the two differences are asserted, so that the choice of the
reference is checked too.
"""

from __future__ import annotations

import array
import math
import os
from pathlib import Path

import pytest

from dobc_ros import sim
from dobc_ros.core import params_file
from dobc_ros.core.config import NODES, load_params_file, validate
from dobc_ros.core.records import read_csv

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import parameter_dict_from_yaml_file  # noqa: E402

from ros_helpers import fresh_domain_id  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "config").glob("*.yaml"))
FQNS = [f"/dobc/{n}" for n in NODES]
#: declared by every rclpy node whether the file has them or not
RCLPY_OWN = ("use_sim_time", "start_type_description_service")

#: exponent literals, integer/double/bool/string typing and every wildcard form, in an order where file order matters
TRICKY = """\
/dobc/adaptive_fuzzy_controller:
  ros__parameters:
    gamma: 7.0          # replaced by the later /** section (rcl: file order, not specificity)
    delta: 5e-4
    beta: .5
    k: [1e3]
/**:
  ros__parameters:
    plant: chen2014_eq52
    n: 2
    control_rate: 1e3
    gamma: 3
    flag: yes
    text: "5"
    hex: 0x1A
    octal: 017
    not_octal: 08
    big: 99999999999999999999
    too_big: 1e999
    neg: -1e-3
    trailing_dot: 1.
    nested: {a: 1, b: {c: 2.5}}
/**/plant_simulator:
  ros__parameters:
    saturation_lower: [-30.0, -3.75]
    integration_step: 1e-3
/*/disturbance_observer:
  ros__parameters:
    observer_gain: [2e2]
    flags: [true, false, on]
/dobc/*:
  ros__parameters:
    names: [a, b]
reference_generator:
  ros__parameters:
    reference_offsets: [9.0, 9.0]   # the root namespace's node: not /dobc/reference_generator
/dobc:
  reference_generator:
    ros__parameters:
      step_time: 2
"""


@pytest.fixture(scope="module")
def context():
    os.environ["ROS_DOMAIN_ID"] = str(fresh_domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    yield ctx
    rclpy.shutdown(context=ctx)


def rcl_overrides(ctx, path: Path, fqn: str) -> dict:
    """The parameters rcl gives node ``fqn`` started with ``--params-file path`` (each declared from its override)."""
    ns, name = fqn.rsplit("/", 1)
    node = Node(name, namespace=ns or "/", context=ctx, cli_args=["--ros-args", "--params-file", str(path)],
                use_global_arguments=False, enable_rosout=False, start_parameter_services=False,
                automatically_declare_parameters_from_overrides=True)
    try:
        return {k: p.value for k, p in node.get_parameters_by_prefix("").items() if k not in RCLPY_OWN}
    finally:
        node.destroy_node()


def same(a, b) -> bool:
    """Equal values of the same Python type (lists element-wise; NaN equals NaN)."""
    if isinstance(a, (list, tuple, array.array)) and isinstance(b, (list, tuple, array.array)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if type(a) is not type(b):
        return False
    return (math.isnan(a) and math.isnan(b)) if isinstance(a, float) and a != a else a == b


def assert_same(ours: dict, ref: dict, where: str) -> None:
    assert set(ours) == set(ref), f"{where}: names differ: only ours {set(ours) - set(ref)}, only rcl {set(ref) - set(ours)}"
    bad = {k: (ours[k], ref[k]) for k in ours if not same(ours[k], ref[k])}
    assert not bad, f"{where}: (ours, rcl) differ: {bad}"


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_read_as_rcl_reads_them(context, path):
    sections = params_file.read(path)
    for fqn in FQNS:
        assert_same(params_file.resolve(sections, fqn), rcl_overrides(context, path, fqn), f"{path.name} {fqn}")


def test_exponent_literals_and_wildcards_read_as_rcl_reads_them(context, tmp_path):
    path = tmp_path / "tricky.yaml"
    path.write_text(TRICKY)
    sections = params_file.read(path)
    for fqn in [*FQNS, "/reference_generator", "/other/ns/plant_simulator"]:
        assert_same(params_file.resolve(sections, fqn), rcl_overrides(context, path, fqn), fqn)
    ctrl = params_file.resolve(sections, "/dobc/adaptive_fuzzy_controller")
    # facts of rcl's rules the comparison above relies on (so it is not two equal mistakes)
    assert ctrl["delta"] == 5e-4 and ctrl["beta"] == 0.5 and ctrl["control_rate"] == 1000.0 and ctrl["k"] == [1000.0]
    assert ctrl["gamma"] == 3 and type(ctrl["gamma"]) is int  # the later /** wins over the exact name before it
    assert ctrl["text"] == "5" and ctrl["flag"] is True and ctrl["too_big"] == "1e999" and ctrl["not_octal"] == 8.0
    assert "reference_offsets" not in params_file.resolve(sections, "/dobc/reference_generator")


@pytest.mark.parametrize("text", ["/**:\n  ros__parameters:\n    k: [1, 2.0]\n", "/**:\n  ros__parameters:\n    gamma:\n",
                                  "/**: &a\n  ros__parameters: {gamma: 3.0}\n/x: *a\n", "/**:\n  gamma: 3.0\n"])
def test_files_rcl_refuses_are_refused(context, tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(Exception, match="parse"):  # rclpy: RCLInvalidROSArgsError "Couldn't parse params file"
        rcl_overrides(context, path, "/dobc/adaptive_fuzzy_controller")
    with pytest.raises(params_file.ParamsFileError):
        params_file.read(path)


def test_where_ours_is_stricter_than_rcl(context, tmp_path):
    """rcl reads a list of one list as that list and takes a mapping in a list as a parameter namespace; both are refused here."""
    for text, rcl in (("k: [[1.0]]", {"k": [1.0]}), ("k: [{a: 1}]", {"k.a": [1]})):
        path = tmp_path / "odd.yaml"
        path.write_text(f"/**:\n  ros__parameters:\n    {text}\n")
        assert rcl_overrides(context, path, "/dobc/x") == rcl
        with pytest.raises(params_file.ParamsFileError, match="only hold scalars"):
            params_file.read(path)


def test_rclpy_yaml_helper_agrees_where_it_implements_rcl(context, tmp_path):
    """``parameter_dict_from_yaml_file`` on files keyed by ``/**`` and full names, with plain literals."""
    for config in CONFIGS:
        values = load_params_file(config)
        for fqn in FQNS:
            path = tmp_path / f"{config.stem}_{fqn.rsplit('/', 1)[1]}.yaml"
            path.write_text(params_file_text(fqn, values))
            helper = {k: rclpy.parameter.Parameter.from_parameter_msg(m).value
                      for k, m in parameter_dict_from_yaml_file(str(path), True, [fqn]).items()}
            assert_same(params_file.resolve(params_file.read(path), fqn), helper, f"{config.name} {fqn}")


def params_file_text(fqn: str, values: dict) -> str:
    import yaml

    return yaml.safe_dump({fqn: {"ros__parameters": values}})


def test_rclpy_yaml_helper_is_not_rcl(context, tmp_path):
    """Why the reference is the node's overrides: the helper types with YAML 1.1 and ignores ``/**/name``."""
    path = tmp_path / "p.yaml"
    path.write_text("/**/adaptive_fuzzy_controller:\n  ros__parameters:\n    gamma: 3.0\n/**:\n  ros__parameters:\n    delta: 5e-4\n")
    fqn = "/dobc/adaptive_fuzzy_controller"
    helper = {k: rclpy.parameter.Parameter.from_parameter_msg(m).value
              for k, m in parameter_dict_from_yaml_file(str(path), True, [fqn]).items()}
    rcl = rcl_overrides(context, path, fqn)
    assert rcl == {"gamma": 3.0, "delta": 5e-4} and helper == {"delta": "5e-4"}
    assert params_file.resolve(params_file.read(path), fqn) == rcl


# ---- dobc-sim with an exponent literal

def test_exponent_literal_runs_in_dobc_sim_as_its_decimal(tmp_path):
    text = (ROOT / "config" / "paper_sec5_working.yaml").read_text()
    assert "    delta: 0.0005 " in text
    outs = []
    for literal in ("0.0005", "5e-4"):
        cfg = tmp_path / f"delta_{literal}.yaml"
        cfg.write_text(text.replace("    delta: 0.0005 ", f"    delta: {literal} "))
        assert validate(load_params_file(cfg))[0]["delta"] == 0.0005
        out = tmp_path / f"{literal}.csv"
        assert sim.command(str(cfg), "sampled", 2.0, str(out), quiet=True) == sim.ExitCode.OK
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    cols, data = read_csv(tmp_path / "5e-4.csv")
    assert data.shape[0] == 2001 and cols[0] == "t"
