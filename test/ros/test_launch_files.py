"""The launch files: every executable, file and parameter they name resolves in the installed package.

The launch wheels (`ros2launch`) are not on the package index, so the files are not run here; what
`ros2 launch` would resolve is checked instead: `$(find-pkg-share ...)` paths in the installed share
directory, `exec` in the package's lib directory, every `$(var ...)` declared by an `<arg>`, and
every `<param name>` a parameter the node declares.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from fingertip_sim.model.params import fields_of
from fingertip_sim.ros.grasp_controller import PARAMETERS as CONTROLLER_PARAMETERS
from fingertip_sim.ros.parameters import PREFIXES, ros_name

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILES = sorted((ROOT / "launch").glob("*.launch.xml"))
SHARE = re.compile(r"\$\(find-pkg-share (\w+)\)/([^\s\"]+)")
VAR = re.compile(r"\$\(var (\w+)\)")


def node_parameters() -> set[str]:
    return {ros_name(p, f.name) for p, t in PREFIXES.items() for f in fields_of(t)}


def test_there_are_launch_files_and_they_are_installed() -> None:
    names = {p.name for p in LAUNCH_FILES}
    assert {"fingertip.launch.xml", "hand.launch.xml", "grasp.launch.xml"} <= names
    share = Path(get_package_share_directory("fingertip_sim")) / "launch"
    assert names <= {p.name for p in share.glob("*.launch.xml")}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_everything_a_launch_file_names_resolves(path: Path) -> None:
    text = path.read_text()
    root = ET.fromstring(text)
    assert root.tag == "launch"
    args = {a.get("name") for a in root.iter("arg")}
    assert set(VAR.findall(text)) <= args, f"undeclared $(var): {set(VAR.findall(text)) - args}"
    for pkg, rel in SHARE.findall(text):
        assert (Path(get_package_share_directory(pkg)) / rel).is_file(), f"$(find-pkg-share {pkg})/{rel}"
    nodes = list(root.iter("node"))
    assert nodes
    for node in nodes:
        pkg, exe = node.get("pkg"), node.get("exec")
        assert pkg is not None and exe is not None
        assert (Path(get_package_prefix(pkg)) / "lib" / pkg / exe).is_file(), f"{pkg} {exe}"
        known = set(CONTROLLER_PARAMETERS) if exe == "grasp_controller" else node_parameters()
        names = {p.get("name") for p in node.iter("param") if p.get("name") is not None}
        assert names <= known, f"{path.name}: unknown parameters {names - known}"


def test_the_hand_gives_each_fingertip_its_own_namespace_and_frames() -> None:
    root = ET.parse(ROOT / "launch" / "hand.launch.xml").getroot()
    groups = list(root.iter("group"))
    namespaces = [g.find("push-ros-namespace").get("namespace") for g in groups]  # type: ignore[union-attr]
    assert len(namespaces) == len(set(namespaces)) == 5
    frames = [p.get("value") for p in root.iter("param") if p.get("name") in ("frame_id", "plate_frame_id")]
    assert len(frames) == len(set(frames)) == 10


def test_the_one_process_hand_gives_each_finger_of_its_command_line_its_frames() -> None:
    import yaml

    node = ET.parse(ROOT / "launch" / "hand_one_process.launch.xml").getroot().find("node")
    assert node is not None and node.get("exec") == "fingertip_hand"
    fingers = (node.get("args") or "").split()
    sections = yaml.safe_load((ROOT / "config" / "hand.yaml").read_text())
    assert len(fingers) == 5 and {f"/{f}/fingertip_node" for f in fingers} <= set(sections)
    own = [sections[f"/{f}/fingertip_node"]["ros__parameters"] for f in fingers]
    frames = [p[k] for p in own for k in ("frame_id", "plate_frame_id")]
    assert len(frames) == len(set(frames)) == 10
