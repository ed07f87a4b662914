"""The README and the pages of doc/: every subcommand, console script and shipped config is
documented, every relative link resolves, nothing points outside the repository, and the
tables generated from code (node parameters, CAN frame layout) are the code's.

A generated table sits between ``<!-- generated: NAME -->`` and ``<!-- /generated: NAME -->``;
``python test/test_docs.py`` rewrites every such block from the code."""
import contextlib
import io
from pathlib import Path
import re

from cable_vernier.cli import command_modules

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'doc').glob('*.md'))]
BLOCK = re.compile(r'(<!-- generated: ([\w-]+) -->\n)(.*?)(<!-- /generated: \2 -->)', re.S)
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')


def read(path):
    return path.read_text(encoding='utf-8')


def all_text():
    return '\n'.join(read(p) for p in PAGES)


def generated_tables():
    """NAME -> the Markdown the code generates for that block."""
    from cable_vernier import cli
    from cable_vernier.can.bridge_parameters import PARAMETERS
    from cable_vernier.config_file import load_config
    from cable_vernier.core.simulator import SimScenario
    from cable_vernier.ros import monitor_node, sim_node
    from cable_vernier.pipeline.node_parameters import ALL_NODE_SPECS
    from cable_vernier.pipeline.parameters import markdown_table
    from cable_vernier.pipeline.node_parameters import CONFIG_FILE, geometry_specs

    config = load_config('paper29')
    scenario = SimScenario.from_mapping({}, config)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(['can-layout', '--markdown']) == 0
    return {
        'params-geometry': markdown_table([CONFIG_FILE, *geometry_specs(config)]),
        'params-winch-estimator': markdown_table(ALL_NODE_SPECS),
        'params-winch-sim': markdown_table([*sim_node.NODE_SPECS, sim_node.SCENARIO,
                                            *sim_node.scenario_specs(scenario, 0.0)]),
        'params-can-bridge': markdown_table(PARAMETERS),
        'params-cdpr-monitor': markdown_table(monitor_node.NODE_SPECS),
        'can-layout': out.getvalue().strip(),
    }


def blocks():
    """(page, NAME, content) of every generated block."""
    return [(path, m.group(2), m.group(3)) for path in PAGES
            for m in BLOCK.finditer(read(path))]


def slug(heading):
    """GitHub's anchor of a heading."""
    text = heading.strip().lower().replace('`', '')
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', text)
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def anchors(path):
    seen = {}
    result = set()
    in_code = False
    for line in read(path).splitlines():
        if line.startswith('```'):
            in_code = not in_code
        if in_code or not line.startswith('#'):
            continue
        base = slug(line.lstrip('#'))
        n = seen.get(base, 0)
        seen[base] = n + 1
        result.add(base if n == 0 else f'{base}-{n}')
    return result


def test_every_generated_table_matches_the_code():
    tables = generated_tables()
    found = blocks()
    assert sorted(name for _, name, _ in found) == sorted(tables), \
        'each generated table appears exactly once in README.md or doc/'
    for path, name, content in found:
        assert content.strip() == tables[name], \
            f'{path.name}: table {name} is stale: run `python test/test_docs.py`'


def test_every_subcommand_has_a_cli_heading():
    headings = [line for line in read(ROOT / 'doc' / 'cli.md').splitlines()
                if line.startswith('#')]
    for module in command_modules():
        assert any(f'cable-vernier {module.NAME}' in h for h in headings), \
            f'doc/cli.md has no heading for `cable-vernier {module.NAME}`'


def test_every_console_script_is_documented():
    setup = read(ROOT / 'setup.py')
    scripts = re.findall(r"'([\w-]+) = cable_vernier", setup)
    assert 'cable-vernier' in scripts
    readme, nodes = read(ROOT / 'README.md'), read(ROOT / 'doc' / 'nodes.md')
    for script in scripts:
        assert f'`{script}`' in readme, f'README does not name {script}'
        assert f'`{script}`' in nodes or script == 'cable-vernier', script


def test_every_shipped_config_is_mentioned():
    text = all_text()
    for path in sorted((ROOT / 'config').rglob('*')):
        if path.is_file():
            assert path.name in text, f'no page mentions config/{path.name}'


def test_every_relative_link_resolves():
    for page in PAGES:
        for target in LINK.findall(read(page)):
            if re.match(r'[a-z]+:', target):
                continue
            file, _, anchor = target.partition('#')
            dest = (page.parent / file).resolve() if file else page
            assert dest.exists(), f'{page.name}: link to missing {target}'
            if anchor and dest.suffix == '.md':
                assert anchor in anchors(dest), f'{page.name}: no heading #{anchor} in {file}'


def test_every_page_is_linked_from_the_readme_or_the_index():
    linked = set()
    for page in (ROOT / 'README.md', ROOT / 'doc' / 'index.md'):
        linked |= {(page.parent / t.partition('#')[0]).resolve()
                   for t in LINK.findall(read(page)) if not re.match(r'[a-z]+:', t)}
    for page in PAGES[1:]:
        assert page.resolve() in linked, f'{page.name} is linked from neither README nor index'


def test_nothing_cites_files_outside_the_repository():
    for page in PAGES:
        text = read(page)
        for outside in ('/work/', 'DESIGN.md', '/tmp/'):
            assert outside not in text, f'{page.name} cites {outside}'


def test_readme_is_short():
    assert len(read(ROOT / 'README.md').splitlines()) <= 160


def test_sections_and_generated_blocks_are_closed():
    for page in PAGES:
        text = read(page)
        for kind in ('section', 'generated'):
            opened = re.findall(rf'<!-- {kind}: ([\w-]+) -->', text)
            closed = re.findall(rf'<!-- /{kind}: ([\w-]+) -->', text)
            assert opened == closed, page.name


def regenerate():
    """Rewrite every generated block from the code; print the pages changed."""
    tables = generated_tables()
    for path in PAGES:
        old = read(path)
        new = BLOCK.sub(lambda m: f'{m.group(1)}{tables[m.group(2)]}\n{m.group(4)}', old)
        if new != old:
            path.write_text(new, encoding='utf-8')
            print(f'rewrote {path.relative_to(ROOT)}')


if __name__ == '__main__':
    regenerate()
