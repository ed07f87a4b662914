"""The package is a well-formed ament_python package: its manifest names every dependency,
it builds with colcon, the installed console script runs, and the code passes flake8."""
import ast
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent

# import name -> rosdep key in package.xml
ROSDEP_KEYS = {
    'rclpy': 'rclpy', 'std_msgs': 'std_msgs', 'std_srvs': 'std_srvs',
    'sensor_msgs': 'sensor_msgs', 'diagnostic_msgs': 'diagnostic_msgs',
    'rosgraph_msgs': 'rosgraph_msgs', 'builtin_interfaces': 'builtin_interfaces',
    'geometry_msgs': 'geometry_msgs', 'rcl_interfaces': 'rcl_interfaces',
    'ament_index_python': 'ament_index_python', 'launch': 'launch', 'launch_ros': 'launch_ros',
    'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'can': 'python3-can',
    'cantools': 'python3-cantools', 'matplotlib': 'python3-matplotlib',
    'rosbags': 'python3-rosbags', 'setuptools': 'python3-setuptools',
    'canopen': 'python3-canopen',
}


def third_party_imports():
    stdlib = set(sys.stdlib_module_names)
    found = {}
    for path in sorted((ROOT / 'cable_vernier').rglob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in stdlib and top != 'cable_vernier':
                    found.setdefault(top, path.relative_to(ROOT))
    return found


def test_manifest_names_every_dependency():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'cable_vernier'
    assert root.find('export/build_type').text == 'ament_python'
    declared = {e.text for e in root if e.tag in ('depend', 'exec_depend')}
    for module, where in third_party_imports().items():
        assert module in ROSDEP_KEYS, f'{where} imports {module}: add its rosdep key to the test'
        if module in ('launch', 'launch_ros'):
            continue  # only the launch file uses them, on full ROS installs
        assert ROSDEP_KEYS[module] in declared, f'{where} imports {module}: package.xml lacks ' \
            f'<exec_depend>{ROSDEP_KEYS[module]}</exec_depend>'


def test_flake8_clean():
    paths = [p for p in ('cable_vernier', 'test', 'bench', 'launch', 'setup.py')
             if (ROOT / p).exists()]
    result = subprocess.run([sys.executable, '-m', 'flake8', *paths], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.skipif(shutil.which('colcon', path=str(VENV_BIN)) is None,
                    reason='colcon not installed in this environment')
def test_colcon_build_installs_a_working_package(tmp_path):
    src = tmp_path / 'src' / 'cable_vernier'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
        '.hypothesis', '.pytest_cache'))
    build = subprocess.run([str(VENV_BIN / 'colcon'), 'build', '--base-paths', 'src'],
                           cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    share = tmp_path / 'install' / 'cable_vernier' / 'share' / 'cable_vernier'
    assert (share / 'package.xml').exists()
    assert (share / 'config' / 'paper29.yaml').exists()
    lib = tmp_path / 'install' / 'cable_vernier' / 'lib' / 'cable_vernier'
    for script in ('cable-vernier', 'winch_estimator', 'winch_sim', 'can_bridge'):
        assert (lib / script).exists(), script
    # The installed script finds config/ through the ament index, away from the source tree.
    run = subprocess.run(
        ['bash', '-c', f'source install/setup.bash && cd / && '
         f'{lib / "cable-vernier"} events --config paper29 --json'],
        cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert '"distinct": 150' in run.stdout
