"""The package's rooms and their one-way arrows (doc/design.md, layers): every module imports
only modules of its own layer or the layers below, and no module imports itself back through
a circle — lazy imports inside functions included."""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / 'cable_vernier'
# Lower first. Top-level modules sit where their users need them.
LAYERS = [
    ('core',),
    ('netns', 'config_file', 'calibration_file', 'pipeline'),
    ('bag',),
    ('ros',),
    ('can',),
    ('app',),
    ('plots', 'plots_init', 'plots_tracking', 'commands'),
    ('cli', '__main__'),
]
RANK = {room: rank for rank, rooms in enumerate(LAYERS) for room in rooms}
ROS = {'rclpy', 'rosgraph_msgs', 'sensor_msgs', 'std_msgs', 'builtin_interfaces',
       'diagnostic_msgs', 'rcl_interfaces', 'std_srvs', 'geometry_msgs'}
# Libraries a room must not import (the adapters' libraries live in the rooms above).
FORBIDDEN = {
    'core': {'can', 'cantools', 'rosbags', 'yaml', 'matplotlib'} | ROS,
    'pipeline': {'can', 'cantools', 'rosbags', 'matplotlib'} | ROS,
    'bag': {'can', 'cantools', 'matplotlib'} | ROS,
}


def module_name(path):
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def room(module):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def parse(path):
    tree = ast.parse(path.read_text(encoding='utf-8'))
    # Imports only for type checkers (`if TYPE_CHECKING:`) never run.
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, 'id', '') == 'TYPE_CHECKING':
            node.body = []
    return tree


def libraries(path):
    """The top-level names of every absolute import in ``path``, lazy ones included."""
    tops = set()
    for node in ast.walk(parse(path)):
        if isinstance(node, ast.Import):
            tops.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            tops.add(node.module.split('.')[0])
    return tops


def imports(path):
    """Every cable_vernier module ``path`` imports, anywhere in the file."""
    tree = parse(path)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith('cable_vernier'))
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.startswith('cable_vernier'):
            found.add(node.module)
            # `from cable_vernier.x import y` may name a submodule y
            for alias in node.names:
                candidate = f'{node.module}.{alias.name}'
                if (PACKAGE.parent / candidate.replace('.', '/')).with_suffix('.py').exists() \
                        or (PACKAGE.parent / candidate.replace('.', '/')).is_dir():
                    found.add(candidate)
    return found


def graph():
    modules = {module_name(p): p for p in PACKAGE.rglob('*.py')}
    return {name: {i for i in imports(path) if i in modules and i != name}
            for name, path in modules.items()}


def test_every_module_has_a_layer():
    missing = sorted({room(m) for m in graph() if m != 'cable_vernier'} - set(RANK))
    assert not missing, f'modules outside every layer: {missing}'


def test_imports_go_down_the_layers_only():
    upward = []
    for module, targets in graph().items():
        if module == 'cable_vernier':
            continue
        for target in targets:
            if target != 'cable_vernier' and RANK[room(target)] > RANK[room(module)]:
                upward.append(f'{module} -> {target}')
    assert not upward, 'imports against the layers: ' + ', '.join(sorted(upward))


def test_no_import_circle():
    edges = graph()
    # A package imports its own submodules (re-exports); only circles between modules count.
    for module, targets in edges.items():
        edges[module] = {t for t in targets if not t.startswith(module + '.')}
    state, stack, circles = {}, [], []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for target in sorted(edges.get(node, ())):
            if state.get(target) == 'open':
                circles.append(' -> '.join(stack[stack.index(target):] + [target]))
            elif target not in state:
                visit(target)
        stack.pop()
        state[node] = 'done'
    for node in sorted(edges):
        if node not in state:
            visit(node)
    assert not circles, 'import circles: ' + '; '.join(circles)


def test_lower_rooms_import_no_adapter_library():
    """The core, the pipeline and bag/ run without rclpy (bag replay starts no ROS)."""
    found = []
    for room, forbidden in FORBIDDEN.items():
        files = sorted((PACKAGE / room).rglob('*.py'))
        assert len(files) >= 3, room
        for path in files:
            bad = libraries(path) & forbidden
            if bad:
                found.append(f'{path.relative_to(PACKAGE)} imports {sorted(bad)}')
    assert not found, '; '.join(found)
