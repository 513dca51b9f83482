"""The workspace's layout: packages by role, their dependencies a layered DAG that
package.xml declares, and a pure core.

    payload_msgs           interfaces
    swarmlift              the pure core (physics, control law, scenarios, the in-process run)
    swarmlift_sandbox      network namespaces, hosts, guards, child processes, the run secret
    swarmlift_ros          the thin ROS layer (conversions, wire format, QoS, wait sets, scene)
    sim_node, agent_node   the two nodes
    swarmlift_viewer       the live Foxglove view
    swarmlift_bags         recorder, replay, recovery and summaries of bags
    swarmlift_plots        the paper's figures and animations (matplotlib)
    swarmlift_bringup      the mission launcher
    swarmlift_experiments  campaigns and the chaos test (Dask, pyarrow)
    swarmlift_api          the Python front door: load, simulate, read, plot

Every module's imports are read (ast, including imports inside functions); an import of a ROS
package (one of the workspace's, or one the ament index knows) that its package.xml does not
declare fails, and so does any cycle among the workspace's packages.
"""

import ast
import os
import pathlib
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
from workspace_env import without_workspace

from conftest import ROOT

PACKAGES = ['payload_msgs', 'swarmlift', 'swarmlift_sandbox', 'swarmlift_ros', 'sim_node',
            'agent_node', 'swarmlift_viewer', 'swarmlift_bags', 'swarmlift_plots',
            'swarmlift_bringup', 'swarmlift_experiments', 'swarmlift_api']
PYTHON_PACKAGES = PACKAGES[1:]
# Python libraries by the rosdep key package.xml declares them with
PYTHON_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'numba': 'python3-numba',
               'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
               'dask': 'python3-dask', 'distributed': 'python3-distributed',
               'pyarrow': 'python3-pyarrow'}
PURE = {'swarmlift'}
# packages that must not import rclpy, nor any package that does
NO_RCLPY = {'swarmlift', 'swarmlift_sandbox'}
# what the launcher must not pull in: the figures' and the campaigns' libraries
NOT_FOR_THE_LAUNCHER = {'matplotlib', 'dask', 'distributed', 'pyarrow'}
# allowed layer of each package: a package may depend only on lower layers
LAYER = {'payload_msgs': 0, 'swarmlift': 0, 'swarmlift_sandbox': 1, 'swarmlift_ros': 2,
         'sim_node': 3, 'agent_node': 3, 'swarmlift_viewer': 3, 'swarmlift_bags': 4,
         'swarmlift_plots': 5, 'swarmlift_bringup': 5, 'swarmlift_experiments': 6,
         'swarmlift_api': 6}


def declared(pkg: str) -> set[str]:
    root = ET.parse(ROOT / pkg / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_depend', 'build_export_depend')
    return {e.text.strip() for tag in tags for e in root.findall(tag)}


def ros_packages() -> set[str]:
    """Every package the ament index knows (the venv's ROS wheels and this workspace)."""
    found = set()
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        index = pathlib.Path(prefix, 'share', 'ament_index', 'resource_index', 'packages')
        if index.is_dir():
            found |= {p.name for p in index.iterdir()}
    return found


def modules(pkg: str):
    yield from sorted((ROOT / pkg / pkg).rglob('*.py'))


def imported(path: pathlib.Path) -> set[str]:
    """Top-level names of every module a file imports (absolute imports)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split('.')[0])
    return out


def test_every_python_package_installs_its_modules():
    from setuptools import find_packages
    for pkg in PYTHON_PACKAGES:
        found = find_packages(str(ROOT / pkg), exclude=['test'])
        # the package and its sub-packages, and every folder of modules is one of them
        folders = {'.'.join(d.relative_to(ROOT / pkg).parts) for d in (ROOT / pkg / pkg).rglob('*')
                   if d.is_dir() and any(d.glob('*.py'))} | {pkg}
        assert found[0] == pkg and set(found) == folders, (pkg, found)
        assert (ROOT / pkg / 'resource' / pkg).is_file(), pkg


def test_every_ros_import_is_declared_and_the_core_needs_no_ros_package():
    ros = ros_packages() | set(PACKAGES)
    problems = []
    for pkg in PYTHON_PACKAGES:
        deps = declared(pkg)
        for path in modules(pkg):
            for name in sorted(imported(path) - {pkg}):
                if name in ros and name not in deps:
                    problems.append(f'{path.relative_to(ROOT)} imports {name}, which '
                                    f'{pkg}/package.xml does not declare')
                if name in PYTHON_KEYS and PYTHON_KEYS[name] not in deps:
                    problems.append(f'{path.relative_to(ROOT)} imports {name}: declare '
                                    f'{PYTHON_KEYS[name]} in {pkg}/package.xml')
                if pkg in PURE and name in ros:
                    problems.append(f'{path.relative_to(ROOT)}: the pure core imports the ROS '
                                    f'package {name}')
        if pkg in PURE:
            problems += [f'{pkg}/package.xml declares the ROS package {d}'
                         for d in sorted(deps & ros)]
    assert not problems, '\n'.join(problems)


def test_the_workspace_dependencies_are_a_layered_dag():
    graph = {pkg: declared(pkg) & set(PACKAGES) for pkg in PACKAGES}
    for pkg, deps in graph.items():
        for dep in deps:
            assert LAYER[dep] < LAYER[pkg], f'{pkg} depends on {dep}, a layer not below it'
    # and no cycle (implied by the layers; checked on its own so that a change of LAYER
    # cannot hide one)
    assert_acyclic(graph, 'dependency cycle')


def assert_acyclic(graph: dict[str, set[str]], what: str) -> None:
    """Fail naming the first cycle a depth-first walk of ``graph`` finds."""
    state: dict[str, int] = {}

    def visit(node, path):
        assert state.get(node) != 1, f'{what}: {" -> ".join(path + [node])}'
        if state.get(node) == 2:
            return
        state[node] = 1
        for d in sorted(graph[node]):
            visit(d, path + [node])
        state[node] = 2

    for node in sorted(graph):
        visit(node, [])


def test_the_launcher_needs_neither_the_figures_nor_the_campaigns():
    """Everything the launcher depends on, to the bottom, imports none of matplotlib, Dask
    or pyarrow: a plain launcher install does not pull them in."""
    graph = {pkg: declared(pkg) & set(PACKAGES) for pkg in PACKAGES}
    needed, todo = set(), ['swarmlift_bringup']
    while todo:
        pkg = todo.pop()
        if pkg not in needed:
            needed.add(pkg)
            todo += graph[pkg]
    assert 'swarmlift_plots' not in needed and 'swarmlift_experiments' not in needed
    keys = {PYTHON_KEYS[m] for m in NOT_FOR_THE_LAUNCHER}
    problems = [f'{pkg} declares {k}' for pkg in needed if pkg in PYTHON_PACKAGES
                for k in sorted(declared(pkg) & keys)]
    problems += [f'{path.relative_to(ROOT)} imports {m}' for pkg in needed - {'payload_msgs'}
                 for path in modules(pkg) for m in sorted(imported(path) & NOT_FOR_THE_LAUNCHER)]
    assert not problems, '\n'.join(problems)


def test_the_sandbox_and_the_core_import_no_rclpy_package():
    ros = ros_packages() | set(PACKAGES)
    problems = [f'{path.relative_to(ROOT)} imports {name}' for pkg in sorted(NO_RCLPY)
                for path in modules(pkg) for name in sorted(imported(path))
                if name in ros and name not in NO_RCLPY]
    assert not problems, '\n'.join(problems)


def test_the_checks_see_an_undeclared_import(tmp_path):
    # the import reader finds imports inside functions too (the launcher's are)
    src = tmp_path / 'm.py'
    src.write_text('import os\n\ndef f():\n    from sim_node.settings import Mode\n')
    assert imported(src) == {'os', 'sim_node'}


@pytest.mark.parametrize('modules_', [
    'swarmlift.physics swarmlift.sensing swarmlift.world swarmlift.controller '
    'swarmlift.scenario swarmlift.metrics swarmlift.trajectory swarmlift.attitude swarmlift.files '
    'swarmlift.failures swarmlift.exitcodes swarmlift.scenario_checks',
    'sim_node.command_checks sim_node.backpressure sim_node.settings',
    'swarmlift_viewer.viewer swarmlift_ros.topics',
    # the launcher and the chaos driver run before they isolate themselves: rclpy's import
    # maps shared memory in the machine's /dev/shm
    'swarmlift_bringup.launcher swarmlift_experiments.chaos.drive',
    'swarmlift.inprocess',
    'swarmlift_sandbox.isolation swarmlift_sandbox.hosts swarmlift_sandbox.rosnet '
    'swarmlift_sandbox.guard swarmlift_sandbox.children swarmlift_sandbox.runfolder '
    'swarmlift_sandbox.auth',
])
def test_pure_modules_do_not_import_rclpy(modules_):
    code = (f'import sys, importlib; [importlib.import_module(m) for m in {modules_.split()!r}]; '
            'sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0


@pytest.mark.long
@pytest.mark.slow
@pytest.mark.ros
def test_an_installed_workspace_runs_without_the_source_tree(tmp_path):
    """A plain ``colcon build`` (no --symlink-install) into a fresh install base; then a short
    mission, the in-process runner and a bag summary from the installed entry points alone,
    run from a folder of their own, with no source folder on PYTHONPATH."""
    venv = pathlib.Path(sys.prefix)
    install, work = tmp_path / 'install', tmp_path / 'work'
    work.mkdir()
    # the environment without the developer workspace: no variable names the source tree
    # (the venv with the ROS wheels may live inside it, as .venv does)
    def source_tree(part):
        return str(ROOT) in part and str(venv) not in part

    env = without_workspace(ROOT, venv)
    env.update(PATH=f'{venv}/bin:{env["PATH"]}', AMENT_PREFIX_PATH=str(venv),
               CMAKE_PREFIX_PATH=str(venv))
    # payload_msgs, the one CMake package, is most of a build's time (its C and C++ type
    # support): the install base starts with a real copy of the one setup built, and the same
    # colcon call as scripts/setup, without --symlink-install, builds every other package on it
    shutil.copytree(ROOT / 'ros_ws' / 'install' / 'payload_msgs', install / 'payload_msgs',
                    symlinks=False)
    build = subprocess.run(
        [str(venv / 'bin' / 'colcon'), '--log-base', str(tmp_path / 'log'), 'build',
         '--base-paths', str(ROOT / 'ros_ws' / 'src'), '--build-base', str(tmp_path / 'build'),
         '--install-base', str(install), '--packages-skip', 'payload_msgs',
         '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}',
         '-DBUILD_TESTING=OFF', '--event-handlers', 'console_cohesion-', 'summary-'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    for pkg in PYTHON_PACKAGES:  # real copies, not links into the source tree
        site = next((install / pkg / 'lib').glob('python3*/site-packages'))
        assert (site / pkg / '__init__.py').is_file() and \
            not (site / pkg / '__init__.py').is_symlink(), pkg
    assert (install / 'swarmlift' / 'share' / 'swarmlift' / 'scenarios' / 'nominal.yaml'
            ).is_file()
    assert (install / 'swarmlift_experiments' / 'share' / 'swarmlift_experiments' / 'campaigns'
            / 'wind.yaml').is_file()
    assert (install / 'swarmlift_viewer' / 'share' / 'swarmlift_viewer' / 'foxglove'
            / 'swarmlift_layout.json').is_file()

    def run(*cmd, timeout=600):
        script = f'source {install}/setup.bash && exec "$@"'
        return subprocess.run(['bash', '-c', script, 'run', *map(str, cmd)], cwd=work, env=env,
                              capture_output=True, text=True, timeout=timeout)

    where = run('python', '-c', 'import sim_node.sim_ros, swarmlift_bringup.launcher, swarmlift;'
                'print(sim_node.sim_ros.__file__, swarmlift.__file__)')
    assert where.returncode == 0, where.stderr
    assert str(ROOT) not in where.stdout and str(install) in where.stdout, where.stdout
    leaks = run('env')
    assert not [line for line in leaks.stdout.splitlines() if any(
        source_tree(part) for part in line.split(os.pathsep))], 'the source tree leaks in'
    def bin_(pkg, name):
        return install / pkg / 'lib' / pkg / name

    mission = run(bin_('swarmlift_bringup', 'run_mission'), 'nominal', '--duration', '3')
    assert mission.returncode == 0, mission.stdout[-3000:] + mission.stderr[-3000:]
    run_dir = (work / 'runs' / 'latest').resolve()  # runs/ where the command was run
    assert (run_dir / 'summary.json').is_file() and (run_dir / 'run.mcap').is_file()
    summary = run(bin_('swarmlift_bags', 'summary'), run_dir / 'run.mcap')
    assert summary.returncode == 0 and 'run summary: nominal' in summary.stdout, summary.stderr
    simulate = run(bin_('swarmlift_bringup', 'simulate'), 'case1_obstacle', '--duration', '2',
                   '--out', 'c1.npz')
    assert simulate.returncode == 0 and (work / 'c1.npz').is_file(), simulate.stderr
    for node in ('sim_node', 'agent_node'):  # what ros2 run would start
        assert (install / node / 'lib' / node / node).is_file(), node


def test_the_lock_pins_every_package_pip_installed():
    """requirements.lock holds an exact pin of every distribution pip installed in the venv
    (the ones pip itself brings, pip and setuptools, aside; the ros-* wheels' internal dists
    are not pip's): a dependency missing from it (colcon-core's pytest-rerunfailures, rosbags'
    typing_extensions) was installed at whatever version the index had that day."""
    import re
    from importlib import metadata

    def norm(name):
        return re.sub(r'[-_.]+', '-', name).lower()

    lock = {}
    for line in (ROOT / 'requirements.lock').read_text().splitlines():
        line = line.split('#')[0].strip()
        if '==' in line:
            name, version = line.split('==', 1)
            lock[norm(name)] = version.strip()
    unpinned = {}
    for dist in metadata.distributions():
        name = norm(dist.metadata['Name'])
        if (dist.read_text('INSTALLER') or '').strip() == 'pip' and \
                name not in ('pip', 'setuptools') and lock.get(name) != dist.version:
            unpinned[name] = (dist.version, lock.get(name))
    assert not unpinned, f'installed (version, pinned): {unpinned}'


def test_no_module_of_the_workspace_imports_itself_through_others():
    """The imports between modules, type-only ones and those inside functions included, form
    no cycle: a reader follows one direction (chaos/check.py and chaos/drive.py imported each
    other)."""
    names = {}
    for pkg in PYTHON_PACKAGES:
        for path in modules(pkg):
            parts = path.relative_to(ROOT / pkg).with_suffix('').parts
            names['.'.join(parts[:-1] if parts[-1] == '__init__' else parts)] = path
    graph = {}
    for name, path in names.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets = [node.module] + [f'{node.module}.{a.name}' for a in node.names]
            deps |= {t for t in targets if t in names and t != name and
                     not name.startswith(t + '.')}   # a package's own __init__ is no cycle
        graph[name] = deps
    assert_acyclic(graph, 'import cycle')
