"""The ``vss`` command: simulate, replay, analyze, graph, param.

Every subcommand takes ``--rig FILE`` (default: the bundled ``config/vsaut2.yaml``).
Errors in the user's input end with a one-line message saying what was wrong and what to
do, and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np

from vss_ros.rig import DEFAULT_RIG, load_rig


def _progress(total: int, desc: str):
    """A tqdm bar on a terminal (or when forced), silent otherwise."""
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='msg', leave=False,
                disable=not sys.stderr.isatty(), mininterval=0.5)


def _floats(text: str) -> list[float]:
    """One number or a comma-separated list (one per bag)."""
    try:
        values = [float(x) for x in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number or a list like 200,1000')
    if not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise argparse.ArgumentTypeError(f'{text!r}: values must be finite and >= 0')
    return values


def _add_rig(p: argparse.ArgumentParser) -> None:
    p.add_argument('--rig', default=str(DEFAULT_RIG),
                   help='rig file (ROS 2 parameter file with rig.* keys); default: %(default)s')


def _add_estimator(p: argparse.ArgumentParser) -> None:
    from vss_ros.settings import add_arguments
    g = p.add_argument_group('estimator (each flag given overrides --estimator-params)')
    g.add_argument('--estimator-params', default=None,
                   help="ROS 2 parameter file with the estimator and svf nodes' parameters "
                   '(as the nodes read it; documented: config/estimator.yaml)')
    add_arguments(g)


def _estimator_config(args):
    from vss_ros.settings import given_arguments, load_values, to_configs
    values = load_values(args.estimator_params) if args.estimator_params else {}
    values.update(given_arguments(args))
    return to_configs(values)


def cmd_simulate(args) -> int:
    from vss_ros.bag import write_recording
    from vss_ros.effects import Effects, parse_effect
    from vss_ros.profiles import Profile
    from vss_ros_sim.plant import simulate, Wall
    rig = load_rig(args.rig)
    effects = Effects()
    for e in args.effect or ():
        effects = parse_effect(e, effects)
    profile = Profile(kind=args.profile, center=args.center, amplitude=args.amplitude,
                      frequency=args.frequency, seed=args.seed)
    rec = simulate(rig, args.duration, kvsa_reference=args.kvsa,
                   wall=Wall(args.wall_stiffness, args.wall_damping, args.wall_rest),
                   profile=profile,
                   effects=effects)
    if args.drop_rate > 0.0:
        rng = np.random.default_rng(args.seed + 7919)
        drop = rng.random(rec.t.shape[0]) < args.drop_rate
        drop[0] = False
        rec.y[drop] = np.nan
        rec.meta['drop_rate'] = args.drop_rate
    bar = _progress(rec.t.shape[0], 'writing bag')
    write_recording(args.out, rig, rec, progress=bar.update, with_truth=not args.no_truth)
    bar.close()
    print(f'wrote {args.out}: {args.duration:g} s at {rig.sample_rate:g} Hz, Kvsa reference '
          f'{args.kvsa:g} Nm/rad, wall {args.wall_stiffness:g} N/m / {args.wall_damping:g} '
          f'N s/m, profile {args.profile}, effects: {effects.active() or "none"}')
    return 0


def cmd_replay(args) -> int:
    from vss_ros.bag import read_recording
    from vss_ros.replay import replay, summarise, write_estimates_bag, write_estimates_csv
    rig = load_rig(args.rig)
    cfg, svf = _estimator_config(args)
    data = read_recording(args.bag, rig, check_rig=not args.ignore_rig_mismatch)
    result = replay(data, rig, cfg, svf)
    summary = summarise(result)
    truth = data.truth or {}

    def _truth(name):
        col = truth.get(name)
        return float(col[~np.isnan(col)][-1]) if col is not None else None

    contact = result.first_contact()
    print(f'{data.path}: {data.t.shape[0]} samples ({data.t[-1] - data.t[0]:.1f} s), '
          f'{data.missing} missing (predicted only), first contact '
          + (f'at {contact - data.t[0]:.2f} s' if contact is not None else 'never'))
    print('  ' + summary['kw'].line(_truth('kw')))
    print('  ' + summary['dw'].line(_truth('dw')))
    print('  ' + summary['kvsa'].line())
    exact = result.wall_rest_std == 0.0 and result.place_rejected is None
    print('  ' + summary['wall_rest'].line(_truth('wall_rest'))
          + ("  (the rig file's, taken as exact: the data agree)" if exact else ''))
    if result.place_rejected is not None:
        print(f"  the data reject the rig file's wall place (declared exact): the wall is "
              f'{1e3 * result.place_offset:+.1f} mm from it at '
              f'{result.place_rejected - data.t[0]:.2f} s; learnt from there on (wall_rest_std '
              'above 0 learns it from the start)')
    if contact is None and not exact:
        print(f'  no contact found in the data: if the lever touched a wall, its torque stayed '
              f"below contact_threshold ({cfg.contact_threshold:g}) times the free motion's "
              f'RMS or contact_torque_min ({cfg.contact_torque_min:g} Nm): lower them in a '
              'parameter file (as config/estimator.yaml) given with --estimator-params, or '
              "take the rig file's wall place as exact (--wall-rest-std 0)")
    if result.torque_noise > cfg.torque_noise * 1.01:
        print(f'  torque noise raised to {result.torque_noise:.3g} Nm/sqrt(Hz) (torque_noise '
              f'{cfg.torque_noise:g}): the output innovations say the rig has more '
              'unmodelled torque')
    since = result.repeating_since()
    if since is not None:
        print(f'  the readings repeat earlier periods bit for bit from {since - data.t[0]:.2f} s '
              f'on ({result.repeats[-1]:.0f} at the end: a noise-free rig or an exactly '
              'periodic motion): the wall intervals count the copies once')
    starts = result.restarts()
    if starts.size:
        print(f'  wall learnt afresh at {", ".join(f"{t - data.t[0]:.2f}" for t in starts[:10])}'
              f' s{" ..." if starts.size > 10 else ""} (contact found, or a change detected)')
    if args.out:
        bar = _progress(result.t.shape[0], 'writing estimates')
        write_estimates_bag(args.out, rig, result, progress=bar.update)
        bar.close()
        print(f'  estimates bag: {args.out}')
    csv = args.csv or (str(Path(args.out).with_suffix('.csv')) if args.out else None)
    if csv:
        write_estimates_csv(csv, result)
        print(f'  estimates csv: {csv}')
    if args.json:
        out = {k: {'value': v.value, 'low95': v.low, 'high95': v.high,
                   'identifiable': v.identifiable} for k, v in summary.items()}
        out['wall_place'] = {
            'width': result.wall_rest_std, 'rejected': result.place_rejected is not None,
            'offset': None if result.place_rejected is None else result.place_offset,
            'rejected_at': (None if result.place_rejected is None
                            else result.place_rejected - float(data.t[0]))}
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


def cmd_analyze(args) -> int:
    from vss_ros.analysis.workflow import run_analyze
    return run_analyze(args)


def cmd_graph(args) -> int:
    from vss_ros.apps.graph import run_graph
    if args.port is not None:
        args.device = args.port
    return run_graph(args)


def cmd_device(args) -> int:
    import signal
    import threading

    from vss_ros.effects import Effects, parse_effect
    from vss_ros_sim.device import DeviceCore, DeviceOptions, ForeignDevice, PtyDevice
    from vss_ros_sim.plant import Wall
    rig = load_rig(args.rig)
    if args.foreign:
        dev = ForeignDevice(args.link).start()
        kind = 'a foreign (non-vss_ros) device'
    else:
        effects = Effects()
        for e in args.effect or ():
            effects = parse_effect(e, effects)
        core = DeviceCore(rig, Wall(args.wall_stiffness, args.wall_damping), effects,
                          DeviceOptions(off_centre=args.off_centre,
                                        off_centre_homings=args.off_centre_homings,
                                        baud=args.baud, seed=args.seed))
        dev = PtyDevice(core, args.link).start()
        kind = (f'the vsaUT-II device emulator (rig {rig.name}, wall {args.wall_stiffness:g} '
                f'N/m, effects {effects.active() or "none"})')
    print(f'{kind} on {dev.port}' + (f' (link {args.link})' if args.link else ''),
          flush=True)
    print(f'run the bridge with: ros2 run vss_ros bridge --ros-args -p port:={dev.path}',
          flush=True)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    done.wait(args.duration if args.duration > 0 else None)
    dev.close()
    return 0


def cmd_bag(args) -> int:
    from vss_ros.bag import repair_bag
    out, note = repair_bag(args.bag, args.out)
    print(note.replace('. `vss bag repair` writes a complete copy', ''))
    print(f'complete bag written: {out}')
    return 0


def cmd_param(args) -> int:
    from vss_ros.apps.param_tool import run_param
    return run_param(args)


def _parser_simulate(sub) -> None:
    p = sub.add_parser('simulate', help='simulate the rig and write a rosbag2 recording')
    _add_rig(p)
    p.add_argument('--out', required=True, help='output bag directory (must not exist)')
    p.add_argument('--duration', type=float, default=30.0, help='[s]')
    p.add_argument('--kvsa', type=float, default=400.0, help='Kvsa reference [Nm/rad]')
    p.add_argument('--wall-stiffness', type=float, default=1000.0, help='Kw [N/m]')
    p.add_argument('--wall-damping', type=float, default=2.0, help='Dw [N s/m]')
    p.add_argument('--wall-rest', type=float, default=None,
                   help="[m] where the wall really is (default: the rig file's wall_rest)")
    p.add_argument('--profile', default='sine', choices=('sine', 'multisine', 'random', 'hold'))
    p.add_argument('--center', type=float, default=0.15, help='q2 centre [rad]')
    p.add_argument('--amplitude', type=float, default=0.05, help='q2 amplitude [rad]')
    p.add_argument('--frequency', type=float, default=0.5, help='[Hz]')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--effect', action='append', metavar='NAME:KEY=VALUE',
                   help='switch an effect on, e.g. backlash:width=0.012 (repeatable)')
    p.add_argument('--drop-rate', type=float, default=0.0,
                   help='fraction of joint_states samples lost (communication drop-outs)')
    p.add_argument('--no-truth', action='store_true',
                   help='write only what a rig recording holds (no ground truth, no scenario)')
    p.set_defaults(func=cmd_simulate)


def _parser_replay(sub) -> None:
    p = sub.add_parser('replay', help='run SVF + EKF + update law over a recording')
    p.add_argument('bag')
    _add_rig(p)
    _add_estimator(p)
    p.add_argument('--out', help='write the estimates to this bag (and a .csv beside it)')
    p.add_argument('--csv', help='write the estimates to this CSV file')
    p.add_argument('--json', help='write the final estimates with intervals to this file')
    p.add_argument('--ignore-rig-mismatch', action='store_true')
    p.set_defaults(func=cmd_replay)


def _parser_analyze(sub) -> None:
    p = sub.add_parser('analyze', help='what the simulation gets wrong: name the cause, '
                       'extend the model, measure the gain')
    p.add_argument('bags', nargs='+', metavar='BAG')
    _add_rig(p)
    p.add_argument('--wall-stiffness', type=_floats, default=None,
                   help='known Kw [N/m]: one value, or one per bag (200,1000,1000)')
    p.add_argument('--wall-damping', type=_floats, default=None,
                   help='known Dw [N s/m]: one value, or one per bag')
    p.add_argument('--wall-groups', default='shared',
                   help="which bags share a wall: 'shared' (one wall, the default), "
                   "'per-bag', or one label per bag (soft,stiff,stiff); the rig's causes are "
                   'shared by all')
    p.add_argument('--json', required=True, help='write the result (README: vss analyze) here')
    p.add_argument('--report', default=None, help='write an HTML report with plots here')
    p.add_argument('--write-rig', default=None, metavar='FILE',
                   help='write the rig file corrected by the rig values found here')
    p.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='fit the candidates on this running Dask cluster (tcp://host:port); '
                   "default: Dask's configured scheduler, else local processes")
    p.add_argument('--workers', type=int, default=None,
                   help='local worker processes for the candidates (default: the CPU count)')
    p.add_argument('--ignore-rig-mismatch', action='store_true')
    p.set_defaults(func=cmd_analyze)


def _parser_graph(sub) -> None:
    p = sub.add_parser('graph', help='run the live ROS 2 graph on the simulated plant')
    _add_rig(p)
    p.add_argument('--duration', type=float, default=20.0, help='[s] of simulated time')
    p.add_argument('--kvsa', type=float, default=400.0)
    p.add_argument('--wall-stiffness', type=float, default=1000.0)
    p.add_argument('--wall-damping', type=float, default=2.0)
    p.add_argument('--record', default=None, help='record the topics to this bag')
    p.add_argument('--processes', action='store_true',
                   help='one process per node instead of one composed process')
    p.add_argument('--rate-factor', type=float, default=1.0,
                   help='simulated seconds per wall-clock second (1: real time)')
    p.add_argument('--device', default='plant',
                   help="'plant' (plant_sim), 'emulator' (bridge + the device emulator over a "
                        "pty) or a serial port (bridge to that device)")
    p.add_argument('--port', default=None, help='same as --device PORT')
    p.add_argument('--baud', type=int, default=115200, help='bridge baud rate')
    p.add_argument('--effect', action='append', metavar='NAME:KEY=VALUE',
                   help='a plant effect in the device emulator (docs/model.md §1.7), repeatable')
    p.add_argument('--view', action='store_true',
                   help='serve the live view to Foxglove (ws://127.0.0.1:PORT; the view node)')
    p.add_argument('--view-port', type=int, default=8765,
                   help='port of the live view on 127.0.0.1 (0: any free port)')
    p.set_defaults(func=cmd_graph)


def _parser_device(sub) -> None:
    p = sub.add_parser('device', help="emulate the rig's Arduino on a pseudo-terminal "
                       '(the link protocol with the plant simulation behind it)')
    _add_rig(p)
    p.add_argument('--link', default=None,
                   help='also make this symlink to the pty (a path that survives restarts)')
    p.add_argument('--wall-stiffness', type=float, default=1000.0, help='Kw [N/m]')
    p.add_argument('--wall-damping', type=float, default=2.0, help='Dw [N s/m]')
    p.add_argument('--effect', action='append', metavar='NAME:KEY=VALUE',
                   help='switch a plant effect on (docs/model.md §1.7), repeatable')
    p.add_argument('--off-centre', type=float, default=0.0,
                   help='probability that a homing latches the wrong motor index')
    p.add_argument('--off-centre-homings', type=int, default=0,
                   help='the first N homings end off-centre')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--baud', type=int, default=115200,
                   help='the link baud rate it emulates: a sample rate it cannot carry is '
                   'refused (240 bit/s per Hz)')
    p.add_argument('--duration', type=float, default=0.0,
                   help='[s] to run (0: until interrupted)')
    p.add_argument('--foreign', action='store_true',
                   help='be a device that is not ours (streams text), to test the bridge')
    p.set_defaults(func=cmd_device)


def _parser_bag(sub) -> None:
    p = sub.add_parser('bag', help='bag tools: repair a bag whose recorder was killed or that '
                       'is truncated or damaged')
    p.add_argument('action', choices=('repair',))
    p.add_argument('bag', help='the bag directory (or its .mcap file)')
    p.add_argument('out', nargs='?', default=None,
                   help='the complete bag to write (default: BAG_repaired)')
    p.set_defaults(func=cmd_bag)


def _parser_param(sub) -> None:
    p = sub.add_parser('param', help='get, set or list parameters of a running node')
    p.add_argument('action', choices=('get', 'set', 'list'))
    p.add_argument('node', help='node name, e.g. /vsa/estimator')
    p.add_argument('name', nargs='?')
    p.add_argument('value', nargs='?')
    p.add_argument('--timeout', type=float, default=5.0)
    p.set_defaults(func=cmd_param)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='vss', description='vss_ros: a variable stiffness '
                                 'actuator as a stiffness sensor (offline tools).')
    sub = ap.add_subparsers(dest='command', required=True)
    for add in (_parser_simulate, _parser_replay, _parser_analyze, _parser_graph,
                _parser_device, _parser_bag, _parser_param):
        add(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    import vss_ros.bag as bag
    from vss_ros.bag import BagError
    from vss_ros.effects import EffectError
    from vss_ros.estimator import ConfigError
    from vss_ros.rig import RigError
    args = build_parser().parse_args(argv)
    bag.on_recovery = lambda note: print(f'vss {args.command}: {note}', file=sys.stderr)
    try:
        return int(args.func(args) or 0)
    except (BagError, RigError, ConfigError, EffectError, ValueError) as exc:
        print(f'vss {args.command}: error: {exc}', file=sys.stderr)
        return 2



if __name__ == '__main__':
    sys.exit(main())
