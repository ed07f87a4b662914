"""Every subcommand, console script and shipped config is documented in the README."""
from pathlib import Path
import re

from cable_vernier.cli import command_modules

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / 'README.md').read_text(encoding='utf-8')


def test_every_subcommand_has_a_readme_heading():
    headings = [line for line in README.splitlines() if line.startswith('#')]
    for module in command_modules():
        assert any(f'cable-vernier {module.NAME}' in h for h in headings), \
            f'README has no heading for `cable-vernier {module.NAME}`'


def test_every_console_script_is_documented():
    setup = (ROOT / 'setup.py').read_text(encoding='utf-8')
    scripts = re.findall(r"'([\w-]+) = cable_vernier", setup)
    assert 'cable-vernier' in scripts
    for script in scripts:
        assert f'`{script}`' in README or f'{script} ' in README, script


def test_every_shipped_config_is_mentioned():
    for path in sorted((ROOT / 'config').rglob('*')):
        if path.is_file():
            assert path.name in README, f'README does not mention config/{path.name}'


def test_readme_sections_are_closed():
    opened = re.findall(r'<!-- section: ([\w-]+) -->', README)
    closed = re.findall(r'<!-- /section: ([\w-]+) -->', README)
    assert opened == closed
