"""The package's layers: imports only go downwards, and the light tools never load torch or rclpy."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'p2r_ros'
# Bottom to top, as docs/ARCHITECTURE.md §3 lists them; a module may import its own layer and those below.
LAYERS = ('core', 'model', 'inference', 'training', 'synth', 'messages', 'streaming', 'bags', 'ros',
          'viz', 'cli')


def _layer(module: str) -> str:
    """'p2r_ros.bags.offline' -> 'bags'; the package itself counts as the top."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else 'cli'


def _imports(path: Path) -> set[str]:
    """Every p2r_ros module a file imports, at module level or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith('p2r_ros'):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith('p2r_ros'))
    return found


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def test_the_package_tree_is_the_layers():
    subpackages = {p.name for p in PACKAGE.iterdir() if (p / '__init__.py').is_file()}
    assert subpackages == set(LAYERS[:-2])
    modules = {p.stem for p in PACKAGE.glob('*.py')}
    assert modules == {'__init__', 'viz', 'cli'}


@pytest.mark.parametrize('path', sorted(PACKAGE.rglob('*.py')), ids=lambda p: _module_name(p))
def test_imports_only_go_downwards(path):
    own = LAYERS.index(_layer(_module_name(path)))
    upward = sorted(m for m in _imports(path) if m != 'p2r_ros' and LAYERS.index(_layer(m)) > own)
    assert not upward, f'{_module_name(path)} imports from a higher layer: {upward}'


@pytest.mark.parametrize('module', ['p2r_ros.synth.dataset', 'p2r_ros.bags.recording', 'p2r_ros.viz',
                                    'p2r_ros.training.data', 'p2r_ros.core'])
def test_the_generator_bag_and_picture_tools_do_not_load_torch(module):
    probe = f'import sys, {module}; print("torch" in sys.modules, "rclpy.node" in sys.modules)'
    loaded = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True, check=True)
    torch, node = loaded.stdout.split()
    assert torch == 'False' and node == 'False'


def test_the_console_programs_start_on_the_standard_library():
    """`p2r`, `p2r_node` and `p2r_replay` import p2r_ros.cli first: it must load neither numpy nor
    torch nor rclpy, so that their signal and error handling (core/entry.py) is in place within
    milliseconds, before any Ctrl-C can meet an import half done."""
    probe = ('import sys, p2r_ros.cli; '
             'print(sorted(m for m in ("numpy", "torch", "rclpy") if m in sys.modules))')
    loaded = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == '[]'
