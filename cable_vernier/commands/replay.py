"""``cable-vernier replay``: the estimator offline over a bag, every winch found in it."""
from __future__ import annotations

import argparse

from cable_vernier.bag.io import STORAGES, BagReader
from cable_vernier.commands.common import print_json
from cable_vernier.config_file import load_config, read_yaml
from cable_vernier.core.errors import ConfigError

NAME = 'replay'
HELP = 'run the length estimator offline over a bag (joint_states + color_readings)'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory (or .mcap / .db3 file)')
    parser.add_argument('--config', action='append', metavar='[NS=]FILE',
                        help='winch YAML (a path or a name in config/), for every winch or, '
                        'as NS=FILE, for the winch in namespace NS (repeatable; default '
                        'paper29, as the node)')
    parser.add_argument('--winch', action='append', metavar='NS',
                        help='replay only this namespace (repeatable; default: every '
                        'namespace with a color_readings topic)')
    parser.add_argument('--params', metavar='FILE',
                        help="the estimator node's ROS 2 parameters file (config_file, "
                        'geometry, drum_joint, cable_name, initial_length, max_skew, '
                        'estimator.*), so replay runs with the same settings; the options '
                        'below override it')
    parser.add_argument('--drum-joint', metavar='NAME',
                        help='drum joint in joint_states (default drum, as the node)')
    parser.add_argument('--cable-name', metavar='NAME',
                        help='joint name written in cable_length (default cable)')
    parser.add_argument('--initial-length', action='append', metavar='[NS=]M',
                        help='set the length by hand before the first input, like the '
                        "node's initial_length parameter (repeatable per NS)")
    parser.add_argument('--max-skew', type=float, metavar='S',
                        help="the node's max_skew parameter (default 0.1 s)")
    parser.add_argument('--out', metavar='BAG', help='write cable_length, vernier_events and '
                        '/diagnostics into this new bag')
    parser.add_argument('--storage', choices=sorted(STORAGES), default='mcap',
                        help='storage of --out (default mcap)')
    parser.add_argument('--plot', metavar='FILE', help='PNG of the error against '
                        'true_cable_length (or of the length when the bag has no truth); '
                        'keeps every length in memory (about 200 bytes each)')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def per_namespace(values: list[str] | None, option: str, convert) -> tuple[object, dict]:
    """'X' and 'NS=X' values -> (default, {ns: value})."""
    default, specific = None, {}
    for text in values or []:
        ns, sep, value = text.rpartition('=')
        if sep and ns.startswith('/'):
            specific[ns.rstrip('/') or '/'] = convert(value, option)
        else:
            if default is not None:
                raise ConfigError(option, 'given twice for every winch')
            default = convert(text, option)
    return default, specific


def config_value(text: str, option: str):
    try:
        return load_config(text)
    except ConfigError as exc:
        raise ConfigError(option, str(exc)) from None


def length_value(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(option, f'not a number: {text!r}') from None
    if not value > 0:
        raise ConfigError(option, f'must be positive: {text!r}')
    return value


def run(args: argparse.Namespace) -> int:
    from cable_vernier.bag.replay import (find_winches, node_parameters, replay_open_bag,
                                          setup_from_parameters)
    if args.max_skew is not None and not args.max_skew > 0:
        raise ConfigError('--max-skew', f'must be positive: {args.max_skew}')
    document = {}
    if args.params:
        document = read_yaml(args.params)
    default_config, configs = per_namespace(args.config, '--config', config_value)
    default_length, lengths = per_namespace(args.initial_length, '--initial-length',
                                            length_value)
    with BagReader(args.bag) as bag:
        found = find_winches(bag)
        namespaces = found
        if args.winch:
            namespaces = [ns.rstrip('/') or '/' for ns in args.winch]
            for ns in namespaces:
                if ns not in found:
                    raise ConfigError('--winch', f'no {ns}/color_readings in {args.bag} '
                                      f'(winches: {", ".join(found)})')
        for ns in list(configs) + list(lengths):
            if ns not in namespaces:
                raise ConfigError('--config' if ns in configs else '--initial-length',
                                  f'no winch {ns} in the bag (winches: {", ".join(found)})')
        base = default_config or load_config('paper29')
        setups = []
        for ns in namespaces:
            values = node_parameters(document, ns, '--params') if args.params else {}
            if ns in configs or default_config is not None:
                values.pop('config_file', None)  # --config wins over the file
            # the options win over the file, and go through the same check against the
            # node's parameter table
            for key in ('drum_joint', 'cable_name', 'max_skew'):
                if getattr(args, key) is not None:
                    values[key] = getattr(args, key)
            setup = setup_from_parameters(ns, values, configs.get(ns, base),
                                          lambda name: config_value(name, '--params'),
                                          '--params')
            if ns in lengths or default_length is not None:
                setup.initial_length = lengths.get(ns, default_length)
            setups.append(setup)
        # Every sample is kept only for the plot: without it, memory stays flat however long
        # the bag (the figures are computed as the replay goes).
        report, runs = replay_open_bag(bag, setups, args.out, args.storage,
                                       keep_samples=bool(args.plot))
    if args.plot:
        plot(runs, args.plot)
        report['plot'] = args.plot
    if args.out:
        report['out'] = args.out
    if args.json:
        print_json(report)
        return 0
    print_table(report)
    return 0


def mm(value: float | None) -> str:
    return '-' if value is None else f'{value * 1000:.2f}'


def print_table(report: dict) -> None:
    from cable_vernier.bag.replay_stats import WINDOW
    print(f'{"winch":<16} {"lengths":>8} {"init at s":>9} {"rms mm":>8} {"p99 mm":>8} '
          f'{"max mm":>8}  state')
    for w in report['winches']:
        init = '-' if w['initialized_at'] is None else f'{w["initialized_at"]:.2f}'
        bad = {k: v for k, v in w['counters'].items()
               if v and k not in ('joint_states', 'color_readings', 'lengths_published',
                                  'events', 'joint_states_used')}
        print(f'{w["namespace"]:<16} {w["samples"]:>8} {init:>9} {mm(w["rms"]):>8} '
              f'{mm(w["p99"]):>8} {mm(w["max"]):>8}  {w["final_state"]}'
              + (f'  bad input: {bad}' if bad else ''))
    for w in report['winches']:
        rec = w.get('recorded')
        if rec:
            verdict = 'identical' if rec['identical'] else (
                f'{rec["matched"]} of {rec["samples"]} stamps in common, max difference '
                f'{mm(rec["max_difference"])} mm')
            print(f'{w["namespace"]}: against the recorded {rec["topic"]}: {verdict}')
        if w.get('truth_backwards'):
            print(f'{w["namespace"]}: warning: {w["truth_backwards"]} true_cable_length '
                  'samples stamped before a newer one were left out of the error figures '
                  '(the truth\'s clock stepped back)')
        if w.get('truth_window_missed'):
            print(f'{w["namespace"]}: warning: {w["truth_window_missed"]} lengths were not '
                  'compared: the truth they needed had left the window replay keeps (their '
                  f'stamps went back, or the truth lagged them by more than {WINDOW:g} s in '
                  'the bag)')
    if not any(w['truth'] for w in report['winches']):
        print('(no true_cable_length in the bag: no error figures)')
    if 'out' in report:
        print(f'outputs written to {report["out"]}')


def plot(winches, path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    fig, ax = plt.subplots(figsize=(9, 4.5))
    with_truth = any(w.truth_topic and w.truth for w in winches)
    for w in winches:
        if not w.stamps:
            continue
        t = np.asarray(w.stamps)
        if with_truth and w.truth_topic and w.truth:
            order = np.argsort(w.truth_stamps)
            truth = np.interp(t, np.asarray(w.truth_stamps)[order], np.asarray(w.truth)[order])
            ax.plot(t - t[0], (np.asarray(w.lengths) - truth) * 1000, lw=0.8,
                    label=w.namespace)
        else:
            ax.plot(t - t[0], w.lengths, lw=0.8, label=w.namespace)
    ax.set_xlabel('time since the first length, s')
    ax.set_ylabel('length - truth, mm' if with_truth else 'cable length, m')
    ax.set_title('cable-vernier replay')
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=120)
    except OSError as exc:
        raise ConfigError('--plot', f'{path}: {exc}') from None
    finally:
        plt.close(fig)
