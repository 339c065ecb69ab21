"""Packaging checks, without importing rclpy or building anything (STYLE.md 16)."""

import ast
import configparser
from pathlib import Path
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PY_PACKAGES = ['swarm_robot', 'swarm_sim', 'swarm_tracker', 'swarm_analysis']
ALL_PACKAGES = ['swarm_msgs'] + PY_PACKAGES


def setup_kwargs(pkg: str) -> dict:
    """The literal keyword arguments of the setup() call in src/<pkg>/setup.py."""
    tree = ast.parse((ROOT / 'src' / pkg / 'setup.py').read_text())
    consts = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            consts[node.targets[0].id] = node.value.value
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'setup':
            out = {}
            for kw in node.keywords:
                if isinstance(kw.value, ast.Name):
                    out[kw.arg] = consts[kw.value.id]
                else:
                    try:
                        out[kw.arg] = ast.literal_eval(kw.value)
                    except ValueError:
                        out[kw.arg] = None
            return out
    raise AssertionError(f'no setup() call in src/{pkg}/setup.py')


def manifest(pkg: str) -> ET.Element:
    return ET.parse(ROOT / 'src' / pkg / 'package.xml').getroot()


@pytest.mark.parametrize('pkg', ALL_PACKAGES)
def test_manifest_is_format_3_with_a_real_description(pkg):
    root = manifest(pkg)
    assert root.get('format') == '3'
    assert root.findtext('name') == pkg
    desc = ' '.join(root.findtext('description').split())
    assert len(desc) > 40 and 'TODO' not in desc
    assert root.find('license').text and root.find('maintainer').get('email')


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_setup_py_agrees_with_package_xml(pkg):
    kw = setup_kwargs(pkg)
    root = manifest(pkg)
    assert kw['name'] == root.findtext('name') == pkg
    assert kw['version'] == root.findtext('version')
    assert root.find('export/build_type').text == 'ament_python'


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_resource_marker_and_setup_cfg(pkg):
    assert (ROOT / 'src' / pkg / 'resource' / pkg).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / 'src' / pkg / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{pkg}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_every_console_script_target_exists(pkg):
    scripts = setup_kwargs(pkg)['entry_points']['console_scripts']
    for spec in scripts:
        name, target = (s.strip() for s in spec.split('='))
        module, func = target.split(':')
        path = ROOT / 'src' / pkg / (module.replace('.', '/') + '.py')
        assert path.is_file(), f'{spec}: no module file {path}'
        tree = ast.parse(path.read_text())
        funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
        assert func in funcs, f'{spec}: {path.name} has no top-level function {func}()'
        if not name.startswith('swarm-'):
            # node executables are named after their module (STYLE.md 9)
            assert name == module.rsplit('.', 1)[-1], spec


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_python_dependencies_are_declared(pkg):
    """Every swarm_* and ROS package a module imports is an exec_depend of the manifest."""
    declared = {e.text for e in manifest(pkg).iter() if e.tag.endswith('depend')}
    ros_names = {'rclpy', 'swarm_msgs', 'swarm_robot', 'swarm_sim', 'swarm_tracker',
                 'swarm_analysis', 'std_msgs', 'geometry_msgs', 'sensor_msgs',
                 'rosgraph_msgs', 'diagnostic_msgs', 'builtin_interfaces', 'rcl_interfaces'}
    used = set()
    for path in (ROOT / 'src' / pkg / pkg).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                used |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                used.add(node.module.split('.')[0])
    missing = (used & ros_names) - declared - {pkg, 'rcl_interfaces', 'builtin_interfaces'}
    assert not missing, f'{pkg} imports {sorted(missing)} without declaring them in package.xml'


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_core_modules_import_no_ros(pkg):
    """DESIGN.md's one rule: nothing under <pkg>/core imports rclpy or message packages."""
    banned = {'rclpy', 'swarm_msgs', 'std_msgs', 'geometry_msgs', 'sensor_msgs',
              'rosgraph_msgs', 'diagnostic_msgs', 'builtin_interfaces', 'rcl_interfaces'}
    for path in (ROOT / 'src' / pkg / pkg / 'core').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name.split('.')[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module.split('.')[0]]
            assert not set(names) & banned, f'{path.relative_to(ROOT)} imports {names}'


def test_interfaces_are_declared_in_cmake():
    cmake = (ROOT / 'src/swarm_msgs/CMakeLists.txt').read_text()
    msgs = sorted(p.name for p in (ROOT / 'src/swarm_msgs/msg').glob('*.msg'))
    assert {'Opinion.msg', 'RobotState.msg', 'AccelChunk.msg', 'TrialResult.msg'} <= set(msgs)
    for m in msgs:
        assert f'"msg/{m}"' in cmake, f'{m} is not in rosidl_generate_interfaces'
