"""Every benchmark's tables in one Markdown file, ``docs/results.md``, from one command.

Run (from the repository's root, with the venv's Python):
``python -m benchmarks.results --write docs/results.md [--quick] [--only NAME ...]``
(``python benchmarks/results.py ...`` is the same).

Each benchmark runs in a process of its own with the options its section's head shows:
``tabulate(args, echo)`` in ``benchmarks/NAME.py`` gives its tables (columns, rows of cells
as the script prints them, the notes it prints under them) and hands its printed lines to
``echo``, which sends them to stderr here as progress; this tree's ``vss_ros`` comes first
on the path. A section's head names the command line, the date (UTC), the git commit and
the machine; its tables are Markdown tables with the columns the script prints (the
columns in ``BENCHMARKS``: a table whose columns differ from them is written but makes the
exit status 1) and the script's notes under them. Issue references in a script's output
are left out of the document.

``--quick``: the fast benchmarks with fewer seeds (no ROS graph, no firmware, none of the
long analyses), a few minutes, for a contributor; ``--only NAME`` (repeatable): those
benchmarks. With ``--write`` the sections not run are kept from the file as it was, in the
order of ``BENCHMARKS``, and the file is written after each benchmark. Without ``--write``
the document goes to stdout. Prints how long each benchmark took and the total [s]; exits
1 when a benchmark failed or its columns are not the declared ones. A benchmark whose
dependencies are missing (rclpy and pyserial for the ROS graph and the link, the AVR
toolchain and simavr for the firmware) is skipped with a line saying why.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from datetime import datetime, timezone
import importlib
import importlib.util
import json
import os
from pathlib import Path
import platform
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
import traceback

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


@dataclass(frozen=True)
class Benchmark:
    """One script of ``benchmarks/`` as the document shows it."""

    name: str                           # benchmarks/NAME.py
    title: str                          # the section's title
    what: str                           # what its tables measure (the introduction)
    argv: tuple[str, ...]               # its options in the full run
    quick: tuple[str, ...] | None       # in --quick (None: not run there)
    columns: tuple[tuple[str, ...], ...]   # the columns of each table it may print
    needs: tuple[str, ...] = ()         # 'ros', 'serial', 'avr': skipped when missing
    reduced: str = ''                   # why the full run's options are below the defaults


CAUSES = ('none', 'backlash', 'coulomb_fr', 'sensor_del', 'belt_dampi', 'spring_sat',
          'hunt_cross', 'unexplaine')
GRAPH = ('rate', 'mode', 'produced', 'without estimate', 'CPU per process',
         'latency p50 / p99 / max [ms]', 'before: without estimate, p50 / p99')

BENCHMARKS = (
    Benchmark(
        'accuracy', "the report's scenarios",
        "Kw's RMS error after 20 s, Kw at the end, the time until Kw stays within 2 %, Dw at "
        'the end with its 95 % interval, the spread over random motions, how often the '
        "interval holds the truth and the NEES, on the report's scenarios (the project's "
        'plant simulation)',
        ('--seeds', '5'), ('--seeds', '1'),
        (('scenario', 'report', 'target', 'Kw RMS', 'Kw final', '2% in', 'Dw final [95 %]',
          'seeds Kw RMS', 'cover', 'NEES'),)),
    Benchmark(
        'tracking', 'walls elsewhere and walls that change',
        'the time from a change (or the first contact) until Kw stays within 2 %, the Kw '
        'and Dw errors at the end and how much of the time the 95 % intervals hold the '
        "truth, for walls off the rig file's place and walls whose Kw or Dw change; a "
        'fresh start at each change beside it (the oracle), the false and the missed '
        'changes',
        ('--seeds', '8', '--oracle', '--false-changes', '--missed-changes'), ('--seeds', '1'),
        (('scenario', 'to 2 %', 'Kw err', 'Dw end', 'cover', 'Dw cov', 'to 2 %: median, worst',
          '|Kw err| worst', 'cover worst', 'Dw cov worst', 'restarts [s]'),
         ('scenario', 'to 2 %', 'Kw err', 'Dw end', 'cover', 'Dw cov', 'to 2 %: median, worst',
          '|Kw err| worst', 'cover worst', 'Dw cov worst', 'sd_B', 'err/sd_B', 'restarts [s]'),
         ('scenario', 'new wall throughout: own motion', 'median, worst',
          'on the recording itself: own motion', 'median, worst'))),
    Benchmark(
        'reference', 'an independent plant',
        "the report's and the changing-wall scenarios on a plant written apart from the "
        "project's (scipy-integrated), replayed through a bag as `vss replay` does: Kw's "
        'error at the end, Dw with its interval, the coverage of both, the time to 2 % '
        'after a change',
        (), None,
        (('scenario (reference plant, 60 s; the 0.5 Hz sine unless said)', 'report',
          'Kw error', 'Dw [95 %]', 'Kw covered', 'Dw covered', 'to 2 %', 'clip active'),)),
    Benchmark(
        'unseen', 'random rigs, walls and motions',
        'per random draw of encoder, rate, wall, Kvsa, motion and effects: how late the '
        "contact was found, Kw's error and sd at the end, how much of the time its "
        'interval holds the truth; the sum over the draws',
        ('--draws', '120'), ('--draws', '10'),
        (('draw', 'rig', 'Kw', 'Dw', 'Kvsa', 'offset', 'motion', 'par', 'found', 'Kw err',
          '+- sd', 'cover'),
         ('draw', 'rig', 'Kw', 'Dw', 'Kvsa', 'offset', 'motion', 'par', 'found', 'Kw err',
          '+- sd', 'cover', 'sd_B', 'err/sd_B'))),
    Benchmark(
        'information', 'the Cramer-Rao bound',
        'the information bound on Kw of the output reading (quantisation as white noise) '
        "against the targets and the filter's own error, for the 10-bit offsets and steps",
        (), None,
        (('scenario', 'target', 'bound sd: place known', 'unknown', 'P(target)', 'filter RMS',
          'within'),)),
    Benchmark(
        'changes', 'wall changes against the bound',
        "Kw's error after a softer, a stiffer and a lost-then-new wall at 10, 12 and 14 bit "
        '(the place known and learnt) beside the white-noise bound sd_B(t) of the data since '
        'the change: at 2, 5, 10, 15 s, the worst error / sd_B and coverage from 2 s on, the '
        'time to 2 %',
        ('--seeds', '4'), ('--seeds', '1'),
        (('change', 'err/sd_B @2s', 'err/sd_B @5s', 'err/sd_B @10s', 'err/sd_B @15s',
          '|e|/sd_B max', 'cover', 'RMS/sd_B @10', 'to 2 %: median, worst', '2 % late'),)),
    Benchmark(
        'first_contact', "the unknown wall's first second",
        "the wall place's error after the contact is found, 0.3 s later, at 10 and 60 s, "
        "with the filter's sd, Dw then and Kw at the end, by output-encoder resolution",
        ('--bits', '10', '12', '14', '24'), ('--bits', '10', '14'),
        (('encoder', 'found', '+0.3 s', '10 s', '60 s', 'Dw +0.3 s', 'Kw err end',
          'within 1 %'),)),
    Benchmark(
        'noise_model', "the filter's noise model against the rig's",
        "where Dw's lean comes from (reading, filter, plant changed one at a time), and "
        'a plant with more unmodelled torque than the filter assumes (torque noise given '
        'against learnt)',
        ('--motions', '3', '--duration', '40'), ('--motions', '1', '--duration', '20'),
        (('reading / filter / plant', 'Dw at the end', 'Dw sd', 'Dw covered (least)', 'r lag'),
         ('rig', 'plant [mNm/sqrt(Hz)]', 'walls re-learnt', 'Kw error, worst',
          'Kw covered (least)', 'Dw at the end', 'Dw covered (least)',
          'torque noise at the end'))),
    Benchmark(
        'discrepancy', 'the analysis on hidden effects',
        '`vss analyze` on recordings with a hidden effect (or none, or one outside the '
        'catalogue): the cause it names per case, the confusion matrix, the parameter '
        'errors and its wall time',
        ('--cases', '8', '--duration', '20'), None,
        (('rig', 'case', 'named', 'conf', 'gain', 'ok'), ('', *CAUSES)),
        reduced='8 cases of 20 s per rig, one per cause, instead of 40 of 60 s: the '
                "script's defaults take about two hours on this machine"),
    Benchmark(
        'miscalibrated', 'a wrong rig-file value as the cause',
        '`vss analyze` on recordings of a rig whose only difference from its rig file is one '
        'value (5-30 % off): the cause named, the value found, the causes it cannot tell '
        'apart, the Kw error before and after the extended model, its wall time',
        (), None,
        (('case', 'named', 'value error', 'confidence', 'indistinguishable', 'with it',
          'Kw error: nominal -> extended', 'took'),)),
    Benchmark(
        'speed', 'step time and replay speed',
        'the live step (Python calls and compiled kernel), the offline replay and the plant '
        'simulation against real time, the step that finds a wall change',
        (), (),
        (('measurement', 'figure', 'target'),)),
    Benchmark(
        'link', 'the serial link over a pty',
        "the device emulator and the bridge's link over a pty: frames, losses, latency, "
        'jitter, CPU; then the ROS graph over it',
        ('--duration', '60', '--rates', '200', '400'), None,
        (('rate', 'for', 'frames/s received', 'lost', 'bad', 'sample frame', 'command frame',
          'needs bit/s down (8N1)', 'up', 'latency command -> sample p50', 'p99',
          'stamp jitter p50', 'p99', 'CPU bridge loop', 'emulator'), GRAPH),
        needs=('ros', 'serial')),
    Benchmark(
        'graph_latency', "the ROS graph's latency",
        'the live graph over DDS on loopback, each node in its own process and all in one: '
        'samples produced and without an estimate, CPU per process, the latency from '
        'joint_states to the estimate',
        ('--duration', '60', '--rates', '200', '400', '1000'), None, (GRAPH,),
        needs=('ros',)),
    Benchmark(
        'firmware', 'the firmware in simavr',
        "the firmware on the emulated AVR with the bridge's link: samples received, cycles "
        "per sample, the period's headroom, flash and RAM",
        ('--duration', '10'), None,
        (('baud', 'rate', 'samples/s received', 'received', 'lost on the link',
          'periods skipped by the device', 'cycles processing', 'cycles in the interrupt',
          'per sample', 'period busy', 'headroom', 'simavr speed (of real time)'),),
        needs=('avr',)),
)
BY_NAME = {b.name: b for b in BENCHMARKS}

INTRO = """# Benchmark results

Every table the scripts of `benchmarks/` print, as Markdown, written by
`python -m benchmarks.results --write docs/results.md` (see benchmarks/results.py: `--quick`
for a reduced set, `--only NAME` for one benchmark). Each section's head says the command line
that produced it, when, at which commit and on which machine; the numbers are what that run
measured, timings included (this machine is shared: its load average at the start is in the
head). README.md discusses them.

The report (van Keken's 2013 MSc report on the vsaUT-II) gives figures for its own
scenarios only: they stand beside ours in the `report` column of accuracy.py (with
`target`, what this project aims at) and of reference.py. graph_latency.py's `before`
column holds this project's own earlier measurement, speed.py's `target` its targets; the
other tables have no figure of the report to compare.

"""


def clean(text: str) -> str:
    """A cell or a note for the document: runs of white space made one, issue references
    left out."""
    return ' '.join(re.sub(r' ?\(issue \d+\)', '', str(text)).split())


def markdown_table(columns, rows) -> list[str]:
    """The lines of a Markdown table (``|`` in a cell escaped)."""
    def line(cells) -> str:
        return '| ' + ' | '.join(clean(c).replace('|', '\\|') for c in cells) + ' |'
    return [line(columns), '|' + '---|' * len(columns), *(line(r) for r in rows)]


def note(text: str) -> str:
    """A note as a paragraph of its own (a leading list or table mark escaped)."""
    text = clean(text)
    return '\\' + text if text[:1] in '-+*#>|' and text else text


def commit(doc: Path | None) -> str:
    """The short hash of HEAD, '+ local changes' when tracked files differ from it (the
    document ``doc`` aside)."""
    aside = []
    if doc is not None and doc.resolve().is_relative_to(ROOT):
        aside = [f':(exclude){doc.resolve().relative_to(ROOT)}']
    try:
        head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no', '--',
                                '.', *aside], cwd=ROOT, check=True, capture_output=True,
                               text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return 'unknown (not a git checkout)'
    return head + (' + local changes' if dirty else '')


def machine() -> str:
    """Cores, processor (and its model where /proc/cpuinfo names it), Python and numpy
    versions."""
    import numpy
    cpu = platform.processor() or platform.machine()
    if platform.machine() and platform.machine() != cpu:
        cpu += f' ({platform.machine()})'
    try:
        model = re.search(r'^model name\s*: (.+)$', Path('/proc/cpuinfo').read_text(), re.M)
    except OSError:
        model = None
    if model:
        cpu += f' ({model.group(1).strip()})'
    return (f'{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}, '
            f'numpy {numpy.__version__}')


def missing(b: Benchmark) -> str:
    """Why ``b`` cannot run here ('' when it can)."""
    why = []
    if 'ros' in b.needs and importlib.util.find_spec('rclpy') is None:
        why.append('rclpy is not importable (no ROS 2 in this Python)')
    if 'serial' in b.needs and importlib.util.find_spec('serial') is None:
        why.append('pyserial is not installed')
    if 'avr' in b.needs:
        script = (ROOT / 'scripts/firmware_deps.sh').read_text()
        packages = re.search(r'PKGS="([^"]*)"', script).group(1).split()
        if shutil.which('dpkg-query'):
            absent = [p for p in packages if 'install ok installed' not in subprocess.run(
                ['dpkg-query', '-W', '-f=${Status}', p], capture_output=True,
                text=True).stdout]
        else:
            absent = [t for t in ('avr-gcc', 'simavr', 'make') if not shutil.which(t)]
        if absent:
            why.append(f'{", ".join(absent)} missing (scripts/firmware_deps.sh installs them)')
    return '; '.join(why)


def child(name: str, out: str, *argv: str) -> None:
    """In the benchmark's process: its tables (or the error) as JSON into ``out``, its
    printed lines to stdout as they come."""
    try:
        mod = importlib.import_module(name)
        args = mod.arguments().parse_args(list(argv)) if hasattr(mod, 'arguments') else None
        parts = mod.tabulate(args, lambda line: print(line, flush=True))
        result = {'parts': [[list(c), [list(r) for r in rows], list(n)]
                            for c, rows, n in parts]}
    except BaseException as e:  # argparse's SystemExit as well
        traceback.print_exc()
        result = {'error': f'{type(e).__name__}: {e}'}
    Path(out).write_text(json.dumps(result))
    sys.exit(1 if 'error' in result else 0)


CHILD = ('import sys; sys.path.insert(0, sys.argv[1]); import results; '
         'results.child(*sys.argv[2:])')


def run(b: Benchmark, argv: tuple[str, ...]) -> dict:
    """``b`` in a process of its own: {'parts': ...} or {'error': ...}."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT), *filter(None, [env.get('PYTHONPATH')])])
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # DDS stays on this machine
    env.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    sys.stderr.flush()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'tables.json'
        proc = subprocess.run([sys.executable, '-c', CHILD, str(HERE), b.name, str(out),
                               *argv], cwd=ROOT, env=env, stdout=sys.stderr)
        if out.exists():
            return json.loads(out.read_text())
    return {'error': f'the process ended with status {proc.returncode} and no tables'}


def section(b: Benchmark, argv: tuple[str, ...], head: dict, result: dict
            ) -> tuple[str, list[str]]:
    """The section's Markdown, and the problems with its columns. ``head``: started (epoch
    [s]), load (the 1-minute load average then), took [s], commit, machine."""
    when = datetime.fromtimestamp(head['started'], timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    lines = [f'## {b.name}.py: {b.title}', '',
             f'- Command: `{" ".join(["python", f"benchmarks/{b.name}.py", *argv])}`',
             f'- Date: {when}', f'- Commit: {head["commit"]}',
             f'- Machine: {head["machine"]}; load average {head["load"]:.1f} at the start']
    if argv == b.argv and b.reduced:
        lines.append(f"- Options: smaller than the script's defaults: {b.reduced}")
    lines += [f'- Took: {head["took"]:.0f} s', '']
    problems = []
    if 'skipped' in result:
        lines += [f'**Skipped:** {result["skipped"]}.', '']
    elif 'error' in result:
        lines += [f'**Failed:** `{clean(result["error"])[:500]}` (the traceback went to '
                  'stderr).', '']
    for columns, rows, notes in result.get('parts', []):
        names = tuple(clean(c) for c in columns)
        if names not in b.columns:
            problems.append(f'{b.name}: columns {names} are not among the declared ones')
        lines += [*markdown_table(columns, rows), '']
        lines += [x for n in notes if clean(n) for x in (note(n), '')]
    return '\n'.join(lines), problems


def read_sections(text: str) -> dict[str, str]:
    """The sections of a document, by benchmark name."""
    out = {}
    for chunk in re.split(r'\n(?=## )', text):
        m = re.match(r'## (\w+)\.py', chunk)
        if m:
            out[m.group(1)] = chunk.rstrip('\n') + '\n'
    return out


def document(sections: dict[str, str]) -> str:
    """The introduction, the list of benchmarks and the sections in BENCHMARKS' order."""
    listing = ''.join(f'- **{b.name}.py** ({b.title}): {b.what}.\n' for b in BENCHMARKS)
    body = '\n'.join(sections[b.name] for b in BENCHMARKS if b.name in sections)
    return INTRO + listing + '\n' + body


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--write', type=Path, default=None, help='the file (e.g. docs/results.md)')
    ap.add_argument('--quick', action='store_true',
                    help='the fast benchmarks with fewer seeds (no ROS graph, no firmware)')
    ap.add_argument('--only', action='append', choices=list(BY_NAME), default=None,
                    help='this benchmark only (repeatable)')
    a = ap.parse_args()
    if a.only:
        todo = [BY_NAME[n] for n in BY_NAME if n in a.only]
    else:
        todo = [b for b in BENCHMARKS if not a.quick or b.quick is not None]
    sections = {}
    if a.write and a.write.exists():
        sections = read_sections(a.write.read_text())
    report = sys.stdout if a.write else sys.stderr
    at, on = commit(a.write), machine()
    problems, start = [], time.time()
    for b in todo:
        argv = b.quick if a.quick and b.quick is not None else b.argv
        t0 = time.time()
        load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
        why = missing(b)
        result = {'skipped': why} if why else run(b, argv)
        took = time.time() - t0
        head = {'started': t0, 'load': load, 'took': took, 'commit': at, 'machine': on}
        sections[b.name], bad = section(b, argv, head, result)
        problems += bad
        if 'error' in result:
            problems.append(f'{b.name} failed: {result["error"]}')
        status = ('skipped: ' + why if why else 'FAILED' if 'error' in result else 'ok')
        print(f'{b.name:14s} {took:7.1f} s  {status}', file=report, flush=True)
        if a.write:
            a.write.write_text(document(sections))
    print(f'{"total":14s} {time.time() - start:7.1f} s', file=report)
    if not a.write:
        sys.stdout.write(document(sections))
    for p in problems:
        print(p, file=sys.stderr)
    sys.exit(1 if problems else 0)


if __name__ == '__main__':
    main()
