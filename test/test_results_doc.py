"""docs/results.md as ``benchmarks/results.py`` writes it: a section per benchmark the
generator declares, whose head names the command line (the declared options), the date
(UTC), the commit and the machine, and whose tables have the columns declared for that
benchmark, every row as wide as its head. The numbers are not checked, and no benchmark
runs: this reads files only."""
import importlib.util
from pathlib import Path
import re
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / 'docs' / 'results.md'


def _generator():
    """benchmarks/results.py as a module (it imports the standard library only)."""
    spec = importlib.util.spec_from_file_location('results_generator',
                                                  ROOT / 'benchmarks' / 'results.py')
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod        # the dataclass looks its module up
    spec.loader.exec_module(mod)
    return mod


results = _generator()


def _cells(line: str) -> list[str]:
    """A Markdown table line's cells (``\\|`` is a ``|`` within a cell)."""
    inner = line.strip()[1:-1]
    return [c.strip().replace('\\|', '|') for c in re.split(r'(?<!\\)\|', inner)]


def _tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """The Markdown tables in ``text``: (columns, rows)."""
    out, block = [], []
    for line in [*text.splitlines(), '']:
        if line.startswith('|'):
            block.append(line)
            continue
        if block:
            assert re.fullmatch(r'\|(---\|)+', block[1]), block[:2]
            out.append((_cells(block[0]), [_cells(r) for r in block[2:]]))
        block = []
    return out


def _sections() -> dict[str, str]:
    text = DOC.read_text()
    return {m.group(1): chunk for chunk in re.split(r'\n(?=## )', text)
            if (m := re.match(r'## (\w+)\.py', chunk))}


def test_every_benchmark_has_a_section():
    assert set(_sections()) == {b.name for b in results.BENCHMARKS}


@pytest.mark.parametrize('bench', results.BENCHMARKS, ids=lambda b: b.name)
def test_section_head(bench):
    text = _sections()[bench.name]
    command = re.search(r'^- Command: `python benchmarks/(\w+)\.py ?(.*)`$', text, re.M)
    assert command and command.group(1) == bench.name, text[:300]
    argv = tuple(command.group(2).split())
    assert argv in (bench.argv, bench.quick), (argv, bench.argv, bench.quick)
    assert re.search(r'^- Date: \d{4}-\d\d-\d\d \d\d:\d\d UTC$', text, re.M)
    assert re.search(r'^- Commit: ([0-9a-f]{7,40}( \+ local changes)?|unknown .*)$', text, re.M)
    assert re.search(r'^- Machine: \d+ cores, .+, Python \d+\.\d+\.\d+, numpy \S+; load '
                     r'average [\d.]+ at the start$', text, re.M)
    assert re.search(r'^- Took: \d+ s$', text, re.M)


@pytest.mark.parametrize('bench', results.BENCHMARKS, ids=lambda b: b.name)
def test_section_tables_have_the_declared_columns(bench):
    text = _sections()[bench.name]
    tables = _tables(text)
    if not tables:      # a benchmark that could not run says why instead
        assert re.search(r'^\*\*(Skipped|Failed):\*\* ', text, re.M), text[:600]
    for columns, rows in tables:
        assert tuple(columns) in bench.columns, columns
        assert all(len(r) == len(columns) for r in rows), bench.name


def test_markdown_table_escapes_bars_and_spaces():
    lines = results.markdown_table(['|Kw err| worst', 'to 2 %'],
                                   [['  0.41%', ' 0.67s      0.67s'], ['', 'a']])
    columns, rows = _tables('\n'.join(lines))[0]
    assert columns == ['|Kw err| worst', 'to 2 %']
    assert rows == [['0.41%', '0.67s 0.67s'], ['', 'a']]


def test_sections_round_trip():
    """The generator reads back the sections it wrote (what ``--only`` keeps)."""
    text = DOC.read_text()
    sections = results.read_sections(text)
    assert set(sections) == {b.name for b in results.BENCHMARKS}
    assert results.document(sections).split('\n## ', 1)[1] == text.split('\n## ', 1)[1]
