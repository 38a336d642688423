"""Packaging of the workspace: manifests, versions, declared dependencies, pins, colcon's view.

These run without ROS communication but need the set-up .venv (catkin_pkg, colcon).
"""
from __future__ import annotations

import ast
import importlib.metadata
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGES = {"vehstab_core": "ament_python", "vehstab_msgs": "ament_cmake",
            "vehstab_ros": "ament_python"}
PIP_ONLY = "pip: requirements/ros-distro.txt"

# Third-party import -> rosdep key in package.xml, or PIP_ONLY + PyPI name for the packages
# without a rosdep key. An import missing here fails test_imports_are_declared: add it.
IMPORT_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "rclpy": "rclpy",
    "ament_index_python": "ament_index_python",
    "builtin_interfaces": "builtin_interfaces",
    "std_msgs": "std_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "rcl_interfaces": "rcl_interfaces",
    "lifecycle_msgs": "lifecycle_msgs",
    "nav_msgs": "nav_msgs",
    "sensor_msgs": "sensor_msgs",
    "vehstab_msgs": "vehstab_msgs",
    "vehstab_core": "vehstab_core",
    "mcap": (PIP_ONLY, "mcap"),
    "mcap_ros2": (PIP_ONLY, "mcap-ros2-support"),
    "rosbags": (PIP_ONLY, "rosbags"),
    "rerun": (PIP_ONLY, "rerun-sdk"),
    "vehiclemodels": (PIP_ONLY, "commonroad-vehicle-models"),
    "distributed": (PIP_ONLY, "distributed"),
    "pyarrow": (PIP_ONLY, "pyarrow"),
    "numba": (PIP_ONLY, "numba"),
}
# Import name -> distribution name on PyPI (for vehstab_core's pyproject.toml).
DISTRIBUTIONS = {"yaml": "pyyaml", "mcap_ros2": "mcap-ros2-support", "rerun": "rerun-sdk",
                 "vehiclemodels": "commonroad-vehicle-models"}


def _normalise(name: str) -> str:
    """PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(requirement: str) -> str:
    return _normalise(re.split(r"[ <>=!~;\[]", requirement.strip(), maxsplit=1)[0])


def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[_normalise(name)] = version
    return pins


def _third_party_imports(package_dir: Path, own: str) -> dict[str, Path]:
    """Top-level names imported anywhere in ``package_dir`` (lazy imports too), not stdlib."""
    found: dict[str, Path] = {}
    for path in sorted(package_dir.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != own:
                    found.setdefault(top, path)
    return found


@pytest.mark.parametrize("name", list(PACKAGES))
def test_package_xml_is_valid_for_catkin_pkg(name):
    """An invalid manifest makes colcon build an ament_python package as plain Python."""
    package = parse_package(SRC / name / "package.xml")
    package.validate()
    assert package.name == name
    assert package.package_format == 3
    assert [e.content for e in package.exports if e.tagname == "build_type"] == [PACKAGES[name]]
    assert "@" in package.maintainers[0].email


def test_colcon_sees_all_three_packages_with_their_build_types():
    result = subprocess.run(
        [str(Path(sys.prefix) / "bin/colcon"), "list", "--base-paths", "src"],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=True)
    listed = {}
    for line in result.stdout.splitlines():
        name, path, kind = line.split("\t")
        listed[name] = (path, kind)
    assert listed == {name: (f"src/{name}", f"(ros.{kind})") for name, kind in PACKAGES.items()}


def test_versions_agree_between_manifests():
    core = tomllib.loads((SRC / "vehstab_core/pyproject.toml").read_text())["project"]["version"]
    ros = re.search(r'version="([^"]+)"', (SRC / "vehstab_ros/setup.py").read_text()).group(1)
    manifests = {name: parse_package(SRC / name / "package.xml").version for name in PACKAGES}
    assert manifests == {"vehstab_core": core, "vehstab_msgs": core, "vehstab_ros": ros}
    assert importlib.metadata.version("vehstab_core") == core


@pytest.mark.parametrize("name", ["vehstab_core", "vehstab_ros"])
def test_imports_are_declared(name):
    """Every third-party import has an exec_depend in package.xml or a pin for pip users."""
    package = parse_package(SRC / name / "package.xml")
    declared = {d.name for d in package.exec_depends + package.build_export_depends}
    pip_only = set(_pins(ROOT / "requirements/ros-distro.txt"))
    imports = _third_party_imports(SRC / name / name, own=name)
    unknown = {top: str(path) for top, path in imports.items() if top not in IMPORT_KEYS}
    assert not unknown, f"add these imports to IMPORT_KEYS with their rosdep key: {unknown}"
    for top in imports:
        key = IMPORT_KEYS[top]
        if isinstance(key, tuple):
            assert key[1] in pip_only, f"{top}: add {key[1]} to requirements/ros-distro.txt"
        else:
            assert key in declared, f"{name} imports {top}: add <exec_depend>{key}</exec_depend>"


def test_vehstab_core_declares_its_imports_for_pip():
    project = tomllib.loads((SRC / "vehstab_core/pyproject.toml").read_text())["project"]
    requirements = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        requirements += extra
    names = {_requirement_name(r) for r in requirements}
    for top in _third_party_imports(SRC / "vehstab_core/vehstab_core", own="vehstab_core"):
        assert _normalise(DISTRIBUTIONS.get(top, top)) in names, f"pyproject.toml lacks {top}"


def test_vehstab_core_builds_as_a_standalone_wheel(tmp_path):
    """pip-installable on its own: metadata, console script and bundled data files."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "--wheel-dir", str(tmp_path),
                    str(SRC / "vehstab_core")], check=True, timeout=300,
                   capture_output=True, text=True)
    (wheel,) = tmp_path.glob("vehstab_core-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert not [n for n in names if n.startswith(("test/", "tests/"))]
    bundled = sorted(p.relative_to(SRC / "vehstab_core").as_posix()
                     for p in (SRC / "vehstab_core/vehstab_core/logs/msgdefs").rglob("*.msg"))
    assert bundled and set(bundled) <= set(names)
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "vehstab = vehstab_core.cli:main" in text


def test_venv_matches_the_lock_file():
    wanted = _pins(ROOT / "requirements/venv.lock")
    installed = {_normalise(d.metadata["Name"]): d.version
                 for d in importlib.metadata.distributions()}
    wrong = {name: (version, installed.get(name)) for name, version in wanted.items()
             if installed.get(name) != version}
    assert wrong == {}, "(locked, installed); rerun `make setup`"


def test_pip_only_requirements_match_the_lock():
    lock = _pins(ROOT / "requirements/venv.lock")
    for name, version in _pins(ROOT / "requirements/ros-distro.txt").items():
        assert lock.get(name) == version, name


def test_a_run_that_collects_no_test_fails():
    """The README test command fails (pytest exit code 5) when it collects nothing (one small
    module given, so that the check does not import the whole suite)."""
    result = subprocess.run([str(ROOT / "scripts/test.sh"), "src/vehstab_core/test/test_model.py",
                             "-k", "no_test_has_this_name"],
                            cwd=ROOT, capture_output=True, text=True, timeout=300,
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 5, result.stdout + result.stderr
    assert "deselected" in result.stdout
