"""The options of scripts/run_trial.sh and run_experiment.sh, resolved and checked in one place.

``python -m swarm_analysis.launch_params trial [run_trial.sh options]`` parses the options,
resolves the trial's parameters, writes ``OUT/params.yaml`` (the one parameter file of every
node, ``/**: ros__parameters:``, with the yaml library) and prints shell assignments for the
script (``NAME='value'`` lines, read with ``eval``). ``... experiment [run_experiment.sh
options]`` checks the experiment's options and the trial options it passes on (against every
strategy it will run) and prints its assignments. Any bad option, value or file ends it with one
line, ``run_trial: <what was wrong and what is allowed>``, and exit code 2; an option given
without its value is such an error.

Resolution of the robots' and the trial's parameters, lowest first:

1. the preset (``--preset``, or ``preset:`` in the ``--params`` file; default paper): every
   robot parameter, so ``--preset rugbotsim`` runs at its eta 1500 unless told otherwise;
2. the ``--params`` file: a flat mapping of robot parameter names (``swarm_robot.core.params``,
   e.g. the ``best_params.yaml`` that ``swarm-analysis pso`` writes, a full config dump), and
   optionally ``preset`` and the trial keys ``seed``, ``n_robots``, ``fill``, ``t_end``,
   ``drop_prob``, ``sensor``, ``lockstep``; or a trial's own ``params.yaml``
   (``/**: ros__parameters:``);
3. explicit flags (``--strategy``, ``--eta``, ``--seed``, ``--robots``, ``--fill``,
   ``--t-end``, ``--loss``, ``--sensor``, ``--lockstep``, ``--preset``).

A key that a flag and the file both set to different values is an error that names both
(``--eta 1500 conflicts with eta: 1000.0 in best_params.yaml``): nothing overrides silently.
Every value is checked with its spec, the one declaration of the quantity.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import shlex
import sys
from typing import Any

import yaml

from swarm_analysis.node_params import T_END
from swarm_robot.core.params import (
    allowed_text,
    check,
    config_from_dict,
    config_to_dict,
    DROP_PROB,
    N_ROBOTS,
    PARAM_GROUP,
    param_specs,
    ParamSpec,
    parse_text,
    preset,
    PRESETS,
    SEED,
    STRATEGIES,
    value_text,
    why,
    yaml_problem,
)
from swarm_sim.node_params import SIM_NODE_SPECS, TIME_SCALE, VIRTUAL_SWARM_SPECS

FILL = SIM_NODE_SPECS['fill']
RTF = SIM_NODE_SPECS['rtf']
DOMAIN = ParamSpec('int', 0, 101, description='ROS_DOMAIN_ID (0..101: the ids whose ports do '
                   'not collide with ephemeral ports on Linux)')

# the trial keys (not robot parameters) a --params file may hold, with their specs
TRIAL_SPECS: dict[str, ParamSpec] = {
    'seed': SEED, 'n_robots': N_ROBOTS, 'fill': FILL, 't_end': T_END, 'drop_prob': DROP_PROB,
    'sensor': SIM_NODE_SPECS['sensor'], 'lockstep': SIM_NODE_SPECS['lockstep']}
# flag -> the key it sets
FLAG_KEYS = {'--preset': 'preset', '--strategy': 'strategy', '--eta': 'eta', '--seed': 'seed',
             '--robots': 'n_robots', '--fill': 'fill', '--t-end': 't_end', '--loss': 'drop_prob',
             '--sensor': 'sensor', '--lockstep': 'lockstep'}
PRESET = ParamSpec('choice', choices=PRESETS, default='paper',
                   description='robot parameter preset')
# keys of a trial's own params.yaml that are neither robot nor trial parameters
IGNORED_KEYS = ('use_sim_time',)


class UsageError(ValueError):
    """A bad option, value or file (one line, exit 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports an error as one UsageError line instead of exiting."""

    def error(self, message: str):
        raise UsageError(message)


def _spec_of(key: str) -> ParamSpec:
    if key == 'preset':
        return PRESET
    return TRIAL_SPECS.get(key) or param_specs()[key]


def _parse_text(flag: str, text: str, spec: ParamSpec, key: str) -> Any:
    """A flag's text as the value of ``key``, checked with its spec."""
    try:
        return parse_text(key, text, spec)
    except ValueError as exc:
        raise UsageError(f'{flag} {text!r} is not allowed: {why(exc)}') from None


def read_params_file(path: str) -> dict[str, Any]:
    """The keys of a ``--params`` file, each checked (unknown keys and bad values named)."""
    name = os.path.basename(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as exc:
        raise UsageError(f'--params {path!r}: cannot read it: {exc.strerror or exc}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UsageError(f'--params {path!r} is not valid YAML{yaml_problem(exc)}') from None
    if data is None:
        return {}
    if isinstance(data, dict) and '/**' in data:  # a trial's own params.yaml
        try:
            data = dict(data['/**']['ros__parameters'])
        except (KeyError, TypeError):
            raise UsageError(f'--params {path!r}: expected "/**: ros__parameters:" with a '
                             'mapping of parameters') from None
    if not isinstance(data, dict):
        raise UsageError(f'--params {path!r}: expected a mapping of parameter names to '
                         f'values, got {type(data).__name__}')
    allowed = ['preset', *PARAM_GROUP, *TRIAL_SPECS]
    out = {}
    for key, value in data.items():
        if key in IGNORED_KEYS:
            continue
        if key not in allowed:
            raise UsageError(f'--params {name}: unknown parameter {key!r}: allowed are '
                             + ', '.join(allowed))
        try:
            out[key] = check(key, value, _spec_of(key))
        except ValueError as exc:
            raise UsageError(f'--params {name}: {exc}') from None
    return out


def _show(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()


def resolve(flags: dict[str, tuple[str, Any]], file_values: dict[str, Any],
            file_name: str = '') -> dict[str, Any]:
    """The trial's parameters: preset < file < flags; a flag/file disagreement is an error.

    ``flags`` maps a key to ``(flag text as typed, checked value)``; the result holds
    ``preset``, every robot parameter (the resolved RobotConfig) and the trial keys given.
    """
    for key, (text, value) in flags.items():
        if key in file_values and file_values[key] != value:
            flag = next(f for f, k in FLAG_KEYS.items() if k == key)
            raise UsageError(f'{flag} {text}'.strip() + f' conflicts with {key}: '
                             f'{_show(file_values[key])} in {file_name}')
    merged = dict(file_values)
    merged.update({key: value for key, (_, value) in flags.items()})
    name = merged.get('preset', PRESET.default)
    robot = {k: v for k, v in merged.items() if k in PARAM_GROUP}
    try:
        cfg = config_from_dict(robot, preset(name))
    except ValueError as exc:  # a check that involves several parameters
        raise UsageError(str(exc)) from None
    out: dict[str, Any] = {'preset': name}
    out.update(config_to_dict(cfg))
    out.update({k: v for k, v in merged.items() if k in TRIAL_SPECS})
    return out


def _add_value_flags(p: argparse.ArgumentParser, trial_level: bool) -> None:
    """The flags that set robot or trial parameters (each help text from its spec)."""
    specs = param_specs()
    p.add_argument('--preset', help='robot parameter preset: ' + ', '.join(PRESETS)
                   + " (default paper, or the --params file's preset)")
    p.add_argument('--strategy', help=specs['strategy'].description + " (default: the "
                   "preset's)")
    p.add_argument('--eta', help=specs['eta'].description + " (default: the preset's)")
    if trial_level:
        p.add_argument('--seed', help=SEED.description)
        p.add_argument('--robots', help=N_ROBOTS.description)
        p.add_argument('--fill', help=FILL.description)
    p.add_argument('--t-end', dest='t_end', help=T_END.description + ' (default 1200)')
    p.add_argument('--loss', help=DROP_PROB.description + ', applied by each receiving robot '
                   '(default 0)')
    p.add_argument('--params', help='YAML of robot parameters (flat names, '
                   'docs/parameters.md), e.g. the best_params.yaml of swarm-analysis pso')


def trial_parser() -> argparse.ArgumentParser:
    """The options of scripts/run_trial.sh."""
    p = _Parser(prog='run_trial.sh', add_help=False, allow_abbrev=False,
                description='One live trial through the full ROS 2 stack.')
    _add_value_flags(p, trial_level=True)
    p.add_argument('--out', help='output folder (created; must not hold a previous trial)')
    p.add_argument('--rtf', help=RTF.description + ' (sim default 20; ignored with '
                   '--lockstep; bridge default 1, range [0.1, 10])')
    p.add_argument('--sensor', help='sim accelerometer model: ideal (clean, tile under the '
                   'centre) or accelerometer (default ideal)')
    p.add_argument('--lockstep', action='store_true',
                   help='the sim waits for every robot each step instead of free-running')
    p.add_argument('--backend', help='sim (default) or bridge: radio_bridge + virtual_swarm, '
                   'or real robots with --port')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    p.add_argument('--record-sensors', action='store_true',
                   help='sim backend: also record /robot_<i>/accel and /robot_<i>/tof/*')
    p.add_argument('--domain', help=DOMAIN.description + ' (default: a random free one)')
    p.add_argument('--timeout', help='wall-clock limit of the whole trial, whole s '
                   '(default 1800)')
    p.add_argument('--startup-timeout', help='wall s the trial may take to start (every '
                   'process up, /clock running), whole s (default max(120, 60 + 6 per '
                   'robot))')
    p.add_argument('--camera', action='store_true', help='the sim renders the overhead '
                   'camera and camera_node tracks the robots in it (sim backend only)')
    p.add_argument('--port', help="bridge backend with real robots: the radio gateway's "
                   'serial device (--rtf 1, --world required)')
    p.add_argument('--world', help='bridge backend: world.txt of the arena (default: the '
                   'pattern sim_node draws from --seed and --fill)')
    p.add_argument('--radio-loss', dest='radio_loss', help='bridge backend, virtual robots: '
                   'per-attempt radio loss probability (default 0)')
    p.add_argument('--dashboard', action='store_true', help='serve the live view of the '
                   'trial on http://127.0.0.1:8080/ (the dashboard node)')
    p.add_argument('--dashboard-port', dest='dashboard_port', help="the page's port (implies "
                   '--dashboard; 0 = any free port)')
    p.add_argument('-h', '--help', action='store_true', help='show this help')
    return p


def _flag_values(args: argparse.Namespace, parser_flags) -> dict[str, tuple[str, Any]]:
    out = {}
    for flag in parser_flags:
        key = FLAG_KEYS[flag]
        text = getattr(args, key if flag not in ('--robots', '--t-end', '--loss') else
                       {'--robots': 'robots', '--t-end': 't_end', '--loss': 'loss'}[flag])
        if flag == '--lockstep':  # a switch: given or not
            if text:
                out[key] = ('', True)
        elif text is not None:
            out[key] = (text, _parse_text(flag, text, _spec_of(key), key))
    return out


def _number(flag: str, text: str | None, spec: ParamSpec) -> float:
    if text is None:
        return spec.default
    return _parse_text(flag, text, spec, flag.lstrip('-').replace('-', '_'))


def trial(argv: list[str]) -> dict[str, str]:
    """Resolve run_trial.sh's options; write OUT/params.yaml; the shell variables."""
    p = trial_parser()
    args = p.parse_args(argv)
    if args.help:
        return {'HELP': p.format_help()}
    flags = _flag_values(args, ('--preset', '--strategy', '--eta', '--seed', '--robots',
                                '--fill', '--t-end', '--loss', '--sensor', '--lockstep'))
    file_values = read_params_file(args.params) if args.params else {}
    params = resolve(flags, file_values, os.path.basename(args.params or ''))
    for key, flag in (('fill', '--fill F'), ('seed', '--seed S'), ('n_robots', '--robots N')):
        if key not in params:
            raise UsageError(f'{flag} is required (or {key}: in the --params file)')
    params.setdefault('t_end', T_END.default)
    params.setdefault('drop_prob', 0.0)
    backend = args.backend or 'sim'
    if backend not in ('sim', 'bridge'):
        raise UsageError(f'--backend {backend!r} is not allowed: use sim or bridge')
    bridge = backend == 'bridge'
    sensor = params.setdefault('sensor', 'ideal')
    lockstep = params.setdefault('lockstep', False)
    sensors = (VIRTUAL_SWARM_SPECS if bridge else SIM_NODE_SPECS)['sensor'].choices
    if sensor not in sensors:
        raise UsageError(f'sensor {sensor!r} is not allowed with --backend {backend}: use '
                         + ', '.join(sensors))
    rtf = _number('--rtf', args.rtf, TIME_SCALE if bridge else RTF)
    timeout = 1800 if args.timeout is None else _parse_text(
        '--timeout', args.timeout, ParamSpec('int', 1, 10**7), 'timeout')
    startup = None if args.startup_timeout is None else _parse_text(
        '--startup-timeout', args.startup_timeout, ParamSpec('int', 1, 10**7),
        'startup_timeout')
    domain = '' if args.domain is None else str(
        _parse_text('--domain', args.domain, DOMAIN, 'domain'))
    radio_loss = 0.0 if args.radio_loss is None else _parse_text(
        '--radio-loss', args.radio_loss, VIRTUAL_SWARM_SPECS['radio_loss'], 'radio_loss')
    if args.camera and bridge:
        raise UsageError('--camera needs --backend sim (sim_node renders the frames)')
    if bridge:
        if lockstep:
            raise UsageError('--lockstep needs --backend sim (the bridge runs in real time)')
        if args.world and not os.path.isfile(args.world):
            raise UsageError(f'--world {args.world!r}: no such file')
        if args.port:
            if not os.path.exists(args.port):
                raise UsageError(f'--port {args.port!r}: no such device')
            if not args.world:
                raise UsageError("--port needs --world FILE: the physical arena's vibrating "
                                 'tiles (world.txt)')
            if rtf != 1.0:
                raise UsageError(f'--rtf {args.rtf!r} is not allowed with --port: real robots '
                                 'run in real time (1)')
    elif args.port or args.world or args.radio_loss is not None:
        raise UsageError('--port, --world and --radio-loss need --backend bridge')
    http_port = -1  # the dashboard node serves no page
    if args.dashboard_port is not None:
        http_port = _parse_text('--dashboard-port', args.dashboard_port,
                                ParamSpec('int', 0, 65535), 'dashboard_port')
    elif args.dashboard:
        http_port = 8080
    if not args.out:
        raise UsageError('--out DIR is required')
    out = Path(args.out)
    if (out / 'result.json').exists() or (out / 'bag').exists():
        raise UsageError(f'--out {args.out!r} already holds a trial: choose a new folder')
    try:
        (out / 'logs').mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f'--out {args.out!r}: cannot create it: {exc.strerror}') from None
    out = out.resolve()
    param_file = out / 'params.yaml'
    # the sim's sensor model and lock-step are in the file too: the robots step on the sim's
    # StepSync in lock-step, and live-vs-batch's twin uses the same sensor model
    write_params(param_file, params)
    n = int(params['n_robots'])
    return {
        'OUT': str(out), 'PARAM_FILE': str(param_file), 'SEED': str(params['seed']),
        'FILL': repr(float(params['fill'])), 'ROBOTS': str(n),
        'STRATEGY': params['strategy'], 'ETA': repr(params['eta']),
        'T_END': repr(float(params['t_end'])), 'RTF': repr(float(rtf)),
        'SENSOR': sensor, 'LOCKSTEP': _bool(lockstep), 'BACKEND': backend,
        'RECORD': _bool(not args.no_record), 'RECORD_SENSORS': _bool(args.record_sensors),
        'DOMAIN': domain, 'TIMEOUT': str(timeout), 'CAMERA': _bool(args.camera),
        'HTTP_PORT': str(http_port), 'PORT': args.port or '', 'WORLD': args.world or '',
        'RADIO_LOSS': repr(radio_loss),
        # the sim waits for every process to come up (about 3 s each on this machine kind);
        # the monitor, started first, for the processes to start and the sim's wait
        'WAIT_FOR_ROBOTS_S': repr(30.0 + 3.0 * n if startup is None else float(startup)),
        'STARTUP_TIMEOUT_S': repr(float(max(120, 60 + 6 * n) if startup is None
                                        else startup)),
        # the sim stops a second past t_end (the monitor ends the trial at t_end)
        'T_STOP': repr(float(params['t_end']) + 1.0),
    }


def _bool(b: bool) -> str:
    return 'true' if b else 'false'


def write_params(path: Path, params: dict[str, Any]) -> None:
    """The trial's parameter file for every node: ``/**: ros__parameters:`` (STYLE.md 11)."""
    body = {'use_sim_time': True}
    body.update(params)
    for key, value in body.items():  # ROS parameter types: a double is written as one
        spec = None if key in ('use_sim_time', 'preset') else _spec_of(key)
        if spec is not None and spec.kind == 'float':
            body[key] = float(value)
            if not math.isfinite(body[key]):
                raise UsageError(f'{key}={value} is not allowed in a ROS parameter file')
    text = yaml.safe_dump({'/**': {'ros__parameters': body}}, sort_keys=False,
                          default_flow_style=False)
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('# parameters of this trial, for every node: ros2 run <pkg> <exe> --ros-args '
                 f'--params-file {path.name}\n')
        fh.write(text)


def experiment_parser() -> argparse.ArgumentParser:
    """The options of scripts/run_experiment.sh (the rest go to run_trial.sh)."""
    p = _Parser(prog='run_experiment.sh', add_help=False, allow_abbrev=False)
    p.add_argument('--trials')
    p.add_argument('--seed')
    p.add_argument('--strategies')
    p.add_argument('--fill')
    p.add_argument('--robots')
    p.add_argument('--out')
    p.add_argument('-h', '--help', action='store_true')
    return p


def experiment(argv: list[str]) -> dict[str, str]:
    """Check run_experiment.sh's options and the run_trial.sh options it passes on."""
    args, rest = experiment_parser().parse_known_args(argv)
    if args.help:
        return {'HELP': 'help'}
    if args.trials is None:
        raise UsageError('--trials K is required')
    trials = _parse_text('--trials', args.trials, ParamSpec('int', 1, 10**6), 'trials')
    seed = 1 if args.seed is None else _parse_text('--seed', args.seed, SEED, 'seed')
    strategies = (args.strategies or 'none positive soft').split()
    for s in strategies:
        if s not in STRATEGIES:
            raise UsageError(f'--strategies: strategy {s!r} is not allowed: use none, '
                             'positive, soft')
    fill = 0.48 if args.fill is None else _parse_text('--fill', args.fill, FILL, 'fill')
    robots = 5 if args.robots is None else _parse_text('--robots', args.robots, N_ROBOTS,
                                                        'n_robots')
    # the options passed on, checked now for every strategy (not trial by trial)
    targs, unknown = trial_parser().parse_known_args(rest)
    if unknown:
        raise UsageError(f'unknown argument {unknown[0]!r} (see run_trial.sh --help)')
    for name in ('strategy', 'seed', 'robots', 'fill', 'out'):
        if getattr(targs, name) is not None:
            raise UsageError(f'--{name} is set by run_experiment.sh for each trial: use '
                             + {'strategy': '--strategies', 'out': '--out'}.get(name,
                                                                                f'--{name}'))
    file_values = read_params_file(targs.params) if targs.params else {}
    base = _flag_values(targs, ('--preset', '--eta', '--t-end', '--loss', '--sensor',
                                '--lockstep'))
    for s in strategies:
        flags = dict(base, strategy=(s, s), seed=(str(seed), seed),
                     n_robots=(str(robots), robots), fill=(str(fill), fill))
        resolve(flags, file_values, os.path.basename(targs.params or ''))
    return {'TRIALS': str(trials), 'SEED': str(seed), 'STRATEGIES': ' '.join(strategies),
            'FILL': repr(float(fill)), 'ROBOTS': str(robots), 'OUT': args.out or '',
            'PASS': rest}


def flag_table() -> str:
    """Markdown: each run_trial.sh option that sets a parameter, the key, what it allows."""
    lines = ['| option | sets | default | allowed | description |', '|---|---|---|---|---|']
    default = {'preset': "`'paper'`", 'strategy': "the preset's", 'eta': "the preset's",
               'seed': 'required', 'n_robots': 'required', 'fill': 'required',
               't_end': '1200', 'drop_prob': '0', 'sensor': "`'ideal'`", 'lockstep': 'false'}
    for flag, key in FLAG_KEYS.items():
        spec = _spec_of(key)
        lines.append(f'| `{flag}` | `{key}` | {default[key]} | {allowed_text(spec)} | '
                     f'{spec.description} |')
    extra = (('--rtf', RTF, "sim_node `rtf`; with --backend bridge the virtual robots' and "
              "the bridge's `time_scale`, " + allowed_text(TIME_SCALE)),
             ('--radio-loss', VIRTUAL_SWARM_SPECS['radio_loss'], 'virtual_swarm `radio_loss`'))
    for flag, spec, sets in extra:
        lines.append(f'| `{flag}` | {sets} | {value_text(spec.default)} | {allowed_text(spec)} | '
                     f'{spec.description} |')
    return '\n'.join(lines) + '\n'


def shell(values: dict[str, Any]) -> str:
    """``NAME='value'`` lines (a list becomes a bash array) for ``eval``."""
    lines = []
    for name, value in values.items():
        if isinstance(value, list):
            lines.append(f'{name}=(' + ' '.join(shlex.quote(v) for v in value) + ')')
        else:
            lines.append(f'{name}={shlex.quote(str(value))}')
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    """``python -m swarm_analysis.launch_params trial|experiment OPTIONS...``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in ('trial', 'experiment'):
        print('usage: python -m swarm_analysis.launch_params trial|experiment OPTIONS...',
              file=sys.stderr)
        return 2
    what, rest = argv[0], argv[1:]
    prog = 'run_trial' if what == 'trial' else 'run_experiment'
    try:
        values = trial(rest) if what == 'trial' else experiment(rest)
    except UsageError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    sys.stdout.write(shell(values))
    return 0


if __name__ == '__main__':
    sys.exit(main())
