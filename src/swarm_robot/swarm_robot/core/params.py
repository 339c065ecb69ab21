"""Robot parameters: one frozen, validated dataclass per concern, presets, YAML.

Field names are flat and unique across the groups: they are also the ROS parameter names of
``robot_node``, so a params YAML and a Python call share one vocabulary. Every value is checked
on construction; a bad one raises ``ValueError`` naming the parameter, the value and the allowed
range, e.g. ``tau_ms=-5 is out of range: must be in [1, 1e6]``.

Presets (``preset(name)``):

- ``paper``: the paper (P* of the PSO, p_c, eta = 1000, theta_E = 1.55) with the PAPER.md
  defaults for what the paper leaves open.
- ``rugbotsim``: the choices of the authors' released Webots code (RugBotSim, journal branch),
  see docs/algorithm.md for the list and where each one comes from.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, MISSING, replace
import math
import numbers
import os
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import yaml


class ParamSpec(NamedTuple):
    """What a parameter may hold: the one declaration of a quantity, from which validation, ROS
    parameter descriptors (``swarm_robot.node_utils.descriptor``), CLI options and the docs'
    parameter tables (``python -m swarm_robot.core.params --markdown``) are made.

    ``kind`` is 'float', 'int', 'bool', 'choice' (one of ``choices``), 'str' (any text),
    'floats' or 'ints' (a list, each element in [lo, hi]). ``default`` is the value of a
    setting that has no dataclass field to carry it (a node's own settings); ``optional``
    allows None ("not set").
    """

    kind: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    description: str = ''
    lo_open: bool = False
    hi_open: bool = False
    default: Any = None
    optional: bool = False


def _fmt(x: Any) -> str:
    """Format a bound or value compactly: 1e6 rather than 1000000.0."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        return repr(x)
    x = float(x) if not isinstance(x, numbers.Integral) else int(x)
    if isinstance(x, int) and x >= 2**20 and x & (x - 1) == 0:
        return f'2^{x.bit_length() - 1}'
    if isinstance(x, float) and math.isinf(x):
        return 'inf' if x > 0 else '-inf'
    if x != 0 and float(x).is_integer() and abs(x) >= 1e5:
        mant, exp = f'{float(x):.15e}'.split('e')
        mant = mant.rstrip('0').rstrip('.')
        return f'{mant}e{int(exp)}'
    return f'{x:g}' if isinstance(x, float) else str(x)


def _range_text(spec: ParamSpec) -> str:
    left = '(' if spec.lo_open else '['
    right = ')' if spec.hi_open else ']'
    return f'{left}{_fmt(spec.lo)}, {_fmt(spec.hi)}{right}'


def check(name: str, value: Any, spec: ParamSpec) -> Any:
    """Validate ``value`` against ``spec``; return it converted to the builtin type.

    A bad value raises ValueError naming the parameter, the value and what is allowed.
    """
    if value is None and spec.optional:
        return None
    if spec.kind == 'bool':
        if isinstance(value, (bool,)) or type(value).__name__ == 'bool_':
            return bool(value)
        raise ValueError(f'{name}={value!r} is not allowed: must be a bool (true or false)')
    if spec.kind == 'choice':
        if isinstance(value, str) and value in spec.choices:
            return value
        allowed = ', '.join(repr(c) for c in spec.choices)
        raise ValueError(f'{name}={value!r} is not allowed: must be one of {allowed}')
    if spec.kind == 'str':
        if isinstance(value, (str, os.PathLike)):
            return os.fspath(value)
        raise ValueError(f'{name}={value!r} is not allowed: must be a string')
    if spec.kind in ('floats', 'ints'):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise ValueError(f'{name}={value!r} is not allowed: must be a list of '
                             f'{spec.kind[:-1]}s in {_range_text(spec)}')
        one = spec._replace(kind=spec.kind[:-1])
        return tuple(check(f'{name}[{i}]', v, one) for i, v in enumerate(value))
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name}={value!r} is not allowed: must be a number in '
                         f'{_range_text(spec)}')
    if spec.kind == 'int':
        if not float(value).is_integer():
            raise ValueError(f'{name}={_fmt(value)} is not allowed: must be an integer in '
                             f'{_range_text(spec)}')
        value = int(value)
    else:
        value = float(value)
    bad = (math.isnan(value)
           or (value <= spec.lo if spec.lo_open else value < spec.lo)
           or (value >= spec.hi if spec.hi_open else value > spec.hi))
    if bad:
        raise ValueError(f'{name}={_fmt(value)} is out of range: must be in {_range_text(spec)}')
    return value


_check = check


def parse_text(name: str, text: str, spec: ParamSpec) -> Any:
    """A command-line option's text as the value of ``name``: converted to the spec's kind
    and checked (ValueError with ``check``'s message when bad)."""
    value: Any = text
    try:
        if spec.kind == 'float':
            value = float(text)
        elif spec.kind == 'int':
            value = int(text)
    except ValueError:
        pass
    return check(name, value, spec)


def why(exc: ValueError) -> str:
    """What ``check``'s message says is allowed (the text after 'name=value is ...: ')."""
    return str(exc).split(': ', 1)[-1]


def cli_type(name: str, spec: ParamSpec):
    """An argparse ``type=`` for an option that sets ``name``: converted and checked with the
    spec, so the option has the parameter's one bound (error: what is allowed)."""
    import argparse

    def parse(text: str):
        try:
            return parse_text(name, text, spec)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f'{text!r} is not allowed: {why(exc)}') from None
    parse.__name__ = name
    return parse


def cli_help(spec: ParamSpec, default: str | None = None) -> str:
    """An option's help text from its spec: description, what is allowed, the default."""
    d = value_text(spec.default) if default is None else default
    return f'{spec.description}; {allowed_text(spec)} (default {d})'.replace('\\|', '|')


def allowed_text(spec: ParamSpec) -> str:
    """What ``spec`` allows, in words: '[1, 1e6]', "'clamp' | 'abs'", 'true | false', ..."""
    if spec.kind == 'str':
        return 'text'
    text = {'bool': 'true \\| false',
            'choice': ' \\| '.join(f'`{c}`' for c in spec.choices)}.get(spec.kind)
    if text is None:
        text = _range_text(spec)
        if spec.kind in ('floats', 'ints'):
            text = f'list, each in {text}'
    return text + (' or none' if spec.optional else '')


def spec_table(specs: dict[str, ParamSpec], defaults: dict[str, Any] | None = None,
               columns: dict[str, dict[str, Any]] | None = None) -> str:
    """A markdown table of ``specs``: parameter, type, default, allowed, description.

    ``defaults`` (by name) wins over each spec's own ``default``; ``columns`` replaces the one
    default column by several (column title -> values by name, e.g. one per preset).
    """
    kinds = {'float': 'double', 'int': 'int', 'bool': 'bool', 'choice': 'string',
             'str': 'string', 'floats': 'double[]', 'ints': 'int[]'}
    if columns is None:
        columns = {'default': {name: (defaults or {}).get(name, spec.default)
                               for name, spec in specs.items()}}
    head = ['parameter', 'type'] + list(columns) + ['allowed', 'description']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for name, spec in specs.items():
        cells = [f'`{name}`', kinds[spec.kind]]
        cells += [value_text(col.get(name)) for col in columns.values()]
        cells += [allowed_text(spec), spec.description.replace('|', '\\|')]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def value_text(value: Any) -> str:
    """A default as the docs' tables show it: true, `'soft'`, 1e6, [0, 25, -25], -."""
    if value is None:
        return '-'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f"`'{value}'`" if value else "`''`"
    if isinstance(value, (tuple, list)):
        return '[' + ', '.join(_fmt(v) for v in value) + ']'
    return _fmt(value)


def dataclass_specs(cls) -> dict[str, ParamSpec]:
    """The ``SPECS`` of a ``_Validated`` dataclass, each with its field's default."""
    out = {}
    for f in fields(cls):
        if f.name in cls.SPECS:
            default = f.default if f.default_factory is MISSING else f.default_factory()
            out[f.name] = cls.SPECS[f.name]._replace(default=default)
    return out


class _Validated:
    """Mixin: validate and normalise every field listed in ``SPECS`` after construction.

    Every field has a spec, but those named in ``PARTS`` (nested dataclasses that validate
    themselves).
    """

    SPECS: ClassVar[dict[str, ParamSpec]] = {}
    PARTS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in self.PARTS:
                continue
            spec = self.spec(f.name)
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name), spec))
        self._check_together()

    @classmethod
    def spec(cls, name: str) -> ParamSpec:
        """The spec a field is checked with (override for choices from a registry that can
        grow, such as the sensor models)."""
        return cls.SPECS[name]

    def _check_together(self) -> None:
        """Checks that involve several fields (override)."""


Validated = _Validated
"""The mixin under its public name, for the configurations of the other packages."""

_F, _I, _B, _C = 'float', 'int', 'bool', 'choice'

# quantities that several configurations and nodes share: declared here, once
SEED = ParamSpec(_I, 0, 2**62, description='trial seed: trial 0 of this seed, with the batch '
                 "engine's seed layout (swarm_robot.core.rng); 2^62 keeps it a ROS int64")
ROBOT_ID = ParamSpec(_I, 1, 65535, description='robot id (1-based; RobotState.robot_id is a '
                     'uint16)')
N_ROBOTS = ParamSpec(_I, 1, 250, description='robots in the swarm: at most 250, so that every '
                     "robot of a simulated swarm has an id on the nRF24 radio protocol's one "
                     'byte (MAX_ROBOT_ID, docs/radio-protocol.md)')
DT = ParamSpec(_F, 0.001, 0.2, description='physics and control step, s: at most 0.2 s (a robot '
               'at 0.05 m/s moves 1 cm, under a third of its radius, so no contact is missed), '
               'at least 1 ms (a 1200 s trial is then 1.2 M steps)')
DROP_PROB = ParamSpec(_F, 0.0, 1.0, description='probability that a broadcast opinion is '
                      'lost on its way to a receiver')


@dataclass(frozen=True)
class WalkParams(_Validated):
    """Random walk with collision avoidance and pause-sample-move (times in ms as the paper)."""

    gamma0_ms: float = 7565.0
    gamma_ms: float = 15000.0
    tau_ms: float = 2025.0
    theta_c_mm: float = 50.0
    pause_ms: float = 500.0
    run_clamp: str = 'clamp'
    run_min_s: float = 1.0
    run_max_s: float = 30.0
    ca_in_tau: bool = True
    speed_mps: float = 0.05
    turn_rate_rad_s: float = 4.0
    turn_in_tau: bool = True
    tau_reset_on_turn: bool = False
    pause_in_tau: bool = True

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'gamma0_ms': ParamSpec(_F, 0.0, 1e6, description='location of the Cauchy run '
                               'duration (the paper\'s "mean"), ms'),
        'gamma_ms': ParamSpec(_F, 0.0, 1e6, description='scale of the Cauchy run duration '
                              '(the paper\'s "average absolute deviation"), ms'),
        'tau_ms': ParamSpec(_F, 1.0, 1e6, description='sampling interval: an observation is '
                            'taken once more than tau of counted time has passed, ms'),
        'theta_c_mm': ParamSpec(_F, 0.0, 4000.0, description='collision avoidance threshold: '
                                'any ToF range below it starts an avoidance turn, mm'),
        'pause_ms': ParamSpec(_F, 0.0, 1e5, description='standstill while sampling '
                              '(pause-sample-move), ms'),
        'run_clamp': ParamSpec(_C, choices=('clamp', 'abs', 'redraw'), description='how a '
                               'Cauchy run duration is made usable: clip to [run_min_s, '
                               'run_max_s], absolute value, or redraw until inside'),
        'run_min_s': ParamSpec(_F, 0.0, 1e4, description='lower run-duration bound '
                               '(clamp, redraw), s'),
        'run_max_s': ParamSpec(_F, 0.0, 1e5, description='upper run-duration bound '
                               '(clamp, redraw), s'),
        'ca_in_tau': ParamSpec(_B, description='collision-avoidance turning time counts '
                               "towards tau (the paper, every tau ms: true; the authors' code: "
                               'true)'),
        'speed_mps': ParamSpec(_F, 0.0, 1.0, lo_open=True, description='forward speed, m/s'),
        'turn_rate_rad_s': ParamSpec(_F, 0.0, 100.0, lo_open=True, description='turn rate '
                                     'in place, rad/s'),
        'turn_in_tau': ParamSpec(_B, description='random-walk turning time counts towards '
                                 "tau (the paper: true; the authors' code: false)"),
        'tau_reset_on_turn': ParamSpec(_B, description='the tau timer restarts after each '
                                       "random-walk turn (the authors' code: true)"),
        'pause_in_tau': ParamSpec(_B, description='the sampling pause counts towards tau, so '
                                  "samples start every tau on the robot's clock (the paper: "
                                  "true; the authors' code: false)"),
    }

    def _check_together(self) -> None:
        if self.run_max_s < self.run_min_s:
            raise ValueError(f'run_max_s={_fmt(self.run_max_s)} is out of range: must be in '
                             f'[run_min_s={_fmt(self.run_min_s)}, 1e5]')
        if self.pause_in_tau and self.pause_ms >= self.tau_ms:
            raise ValueError(f'pause_ms={_fmt(self.pause_ms)} is out of range: with '
                             f'pause_in_tau it must be in [0, tau_ms={_fmt(self.tau_ms)}) (a '
                             'pause inside tau must end before the next sample is due)')

    @property
    def gamma0_s(self) -> float:
        """Cauchy location in seconds."""
        return self.gamma0_ms / 1000.0

    @property
    def gamma_s(self) -> float:
        """Cauchy scale in seconds."""
        return self.gamma_ms / 1000.0

    @property
    def tau_s(self) -> float:
        """Sampling interval in seconds."""
        return self.tau_ms / 1000.0

    @property
    def pause_s(self) -> float:
        """Sampling pause in seconds."""
        return self.pause_ms / 1000.0


@dataclass(frozen=True)
class DecisionParams(_Validated):
    """Beta prior and decision rule of Algorithm 1."""

    theta_o: int = 85
    p_c: float = 0.95
    alpha0: float = 1.0
    beta0: float = 1.0
    theta_o_counts_received: bool = False
    decide_on_own_sample_only: bool = True
    soft_revises: bool = True
    accuracy_at: str = 'end'
    track_tau_s: float = 0.0

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'theta_o': ParamSpec(_I, 0, 10**9, description='a decision needs strictly more '
                             'than theta_o observations'),
        'p_c': ParamSpec(_F, 0.5, 1.0, description='credibility threshold: decide 0 when '
                         'p > p_c, 1 when 1 - p > p_c'),
        'alpha0': ParamSpec(_F, 0.0, 1e6, lo_open=True, description='Beta prior alpha'),
        'beta0': ParamSpec(_F, 0.0, 1e6, lo_open=True, description='Beta prior beta'),
        'theta_o_counts_received': ParamSpec(_B, description='theta_o counts own samples '
                                             "plus received messages (the authors' code)"),
        'decide_on_own_sample_only': ParamSpec(_B, description='recompute the belief and '
                                               'check the decision only after an own sample '
                                               "(Algorithm 1 and the authors' code: true; false: "
                                               'also after every received message)'),
        'soft_revises': ParamSpec(_B, description='under soft feedback a decision may be '
                                  "revised (the paper: true; the authors' code: false)"),
        'accuracy_at': ParamSpec(_C, choices=('end', 'decision'), description='accuracy: the '
                                 "mean belief in the correct answer at the swarm's decision "
                                 "time ('end', the paper) or at each robot's own decision "
                                 "('decision')"),
        'track_tau_s': ParamSpec(_F, 0.0, 1e9, description='tracking mode (beyond the '
                                 'paper): the evidence alpha - alpha0, beta - beta0 decays by '
                                 'exp(-dt / track_tau_s) every step and every strategy may '
                                 'revise its decision, s (0 = off: evidence kept for ever, the '
                                 'paper)'),
    }


STRATEGIES = ('none', 'positive', 'soft')
# faulty robots (beyond the paper): kernels.faulty_obs / faulty_message, codes 1.. in order
FAULTS = ('stuck0', 'stuck1', 'silent', 'liar', 'fixed0', 'fixed1')


@dataclass(frozen=True)
class StrategyParams(_Validated):
    """Information sharing strategy: none (u-), positive (u+), soft (u^s)."""

    strategy: str = 'soft'
    eta: float = 1000.0
    k: float = 2.0

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'strategy': ParamSpec(_C, choices=STRATEGIES, description='none = u- (broadcast O), '
                              'positive = u+ (d_f once decided), soft = u^s'),
        'eta': ParamSpec(_F, 0.0, 1e9, description='soft feedback: weight of the Beta '
                         'variance in delta = exp(-eta Var) |1/2 - p|^k'),
        'k': ParamSpec(_F, 0.0, 64.0, description='soft feedback exponent k (the paper: 2)'),
    }


@dataclass(frozen=True)
class SensingParams(_Validated):
    """Vibration detector: first-order high-pass, RMS over a window, threshold."""

    theta_e: float = 1.55
    hp_a1: float = 0.20
    hp_a2: float = 0.60
    hp_a3: float = -0.60
    rate_hz: float = 350.0
    window_s: float = 0.5

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'theta_e': ParamSpec(_F, 0.0, 1e4, description='energy threshold: O = 1 if E > '
                             'theta_e'),
        'hp_a1': ParamSpec(_F, -1.0, 1.0, lo_open=True, hi_open=True, description='high-pass '
                           'feedback coefficient alpha_1 (|alpha_1| < 1 for stability)'),
        'hp_a2': ParamSpec(_F, -100.0, 100.0, description='high-pass coefficient alpha_2 on '
                           'a_i'),
        'hp_a3': ParamSpec(_F, -100.0, 100.0, description='high-pass coefficient alpha_3 on '
                           'a_{i-1}'),
        'rate_hz': ParamSpec(_F, 0.0, 1e5, lo_open=True, description='IMU sample rate, Hz'),
        'window_s': ParamSpec(_F, 0.0, 60.0, lo_open=True, description='sample window, s'),
    }

    def _check_together(self) -> None:
        if self.window_n < 1:
            raise ValueError(f'window_s={_fmt(self.window_s)} is out of range: must be in '
                             f'[{_fmt(0.5 / self.rate_hz)}, 60] at rate_hz='
                             f'{_fmt(self.rate_hz)} (at least one sample)')

    @property
    def window_n(self) -> int:
        """Samples per window: round(window_s * rate_hz)."""
        return int(round(self.window_s * self.rate_hz))


RECEIVE_POLICIES = ('all', 'fifo3')


@dataclass(frozen=True)
class ReceiveParams(_Validated):
    """What happens to received messages: integrate all, or a bounded FIFO read once a cycle."""

    policy: str = 'all'
    depth: int = 3
    read_per: str = 'sample'
    screen_z: float = 0.0
    screen_min: int = 10

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'policy': ParamSpec(_C, choices=RECEIVE_POLICIES, description='all = integrate every '
                            'message; fifo3 = bounded queue, one message read per cycle'),
        'depth': ParamSpec(_I, 1, 4096, description='fifo3: queue depth (nRF24 RX FIFO: 3)'),
        'read_per': ParamSpec(_C, choices=('sample', 'step'), description='fifo3: a cycle is '
                              'one sampling cycle (Algorithm 1 loop) or one control step'),
        'screen_z': ParamSpec(_F, 0.0, 1e3, description='defence (beyond the paper): a message '
                              "is dropped when its sender's share of ones differs from the "
                              "robot's own observations' by more than screen_z standard "
                              'errors (0 = off: every message is used)'),
        'screen_min': ParamSpec(_I, 1, 10**6, description='defence: messages of a sender and '
                                'own observations needed before the screen can drop'),
    }


_GROUPS = ('walk', 'decision', 'strategy', 'sensing', 'receive')


@dataclass(frozen=True)
class RobotConfig:
    """All parameters of one robot (the same for every robot of a trial)."""

    walk: WalkParams = field(default_factory=WalkParams)
    decision: DecisionParams = field(default_factory=DecisionParams)
    strategy: StrategyParams = field(default_factory=StrategyParams)
    sensing: SensingParams = field(default_factory=SensingParams)
    receive: ReceiveParams = field(default_factory=ReceiveParams)

    _TYPES: ClassVar[dict[str, type]] = {
        'walk': WalkParams, 'decision': DecisionParams, 'strategy': StrategyParams,
        'sensing': SensingParams, 'receive': ReceiveParams}

    def __post_init__(self) -> None:
        for name, cls in self._TYPES.items():
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f'{name}={getattr(self, name)!r} is not allowed: must be a '
                                 f'{cls.__name__}')


def _key_index() -> dict[str, str]:
    out: dict[str, str] = {}
    for group in _GROUPS:
        for f in fields(RobotConfig._TYPES[group]):
            if f.name in out:  # pragma: no cover - guarded by a test
                raise RuntimeError(f'parameter name {f.name} is used twice')
            out[f.name] = group
    return out


PARAM_GROUP: dict[str, str] = _key_index()
"""Flat parameter name -> group name ('walk', 'decision', ...)."""


def param_specs() -> dict[str, ParamSpec]:
    """Every flat parameter name with its spec (kind, bounds, choices, description)."""
    return {name: RobotConfig._TYPES[group].SPECS[name] for name, group in PARAM_GROUP.items()}


PRESETS = ('paper', 'rugbotsim')


def preset(name: str = 'paper') -> RobotConfig:
    """The named preset: 'paper' (default) or 'rugbotsim' (the authors' released code)."""
    if name == 'paper':
        return RobotConfig()
    if name == 'rugbotsim':
        return RobotConfig(
            walk=WalkParams(gamma0_ms=7860.0, gamma_ms=10725.0, tau_ms=3778.0,
                            theta_c_mm=55.0, ca_in_tau=True, pause_ms=1000.0,
                            turn_in_tau=False, tau_reset_on_turn=True, pause_in_tau=False),
            decision=DecisionParams(theta_o=381, theta_o_counts_received=True,
                                    decide_on_own_sample_only=True, soft_revises=False,
                                    accuracy_at='decision'),
            strategy=StrategyParams(strategy='soft', eta=1500.0, k=2.0),
            sensing=SensingParams(theta_e=1.33),
        )
    allowed = ', '.join(repr(p) for p in PRESETS)
    raise ValueError(f'preset={name!r} is not allowed: must be one of {allowed}')


def config_to_dict(cfg: RobotConfig) -> dict[str, Any]:
    """Flat dict of every parameter (group order, then field order)."""
    out: dict[str, Any] = {}
    for group in _GROUPS:
        sub = getattr(cfg, group)
        for f in fields(sub):
            out[f.name] = getattr(sub, f.name)
    return out


def config_from_dict(d: dict[str, Any], base: RobotConfig | None = None) -> RobotConfig:
    """Build a config from a flat dict of overrides on ``base`` (default: preset 'paper').

    A key ``preset`` selects the base by name first. An unknown key raises ValueError naming
    it and listing the allowed keys; a bad value raises the parameter's own ValueError.
    """
    d = dict(d)
    if 'preset' in d:
        base = preset(d.pop('preset'))
    elif base is None:
        base = preset('paper')
    changes: dict[str, dict[str, Any]] = {g: {} for g in _GROUPS}
    for key, value in d.items():
        group = PARAM_GROUP.get(key)
        if group is None:
            allowed = ', '.join(['preset'] + list(PARAM_GROUP))
            raise ValueError(f'unknown parameter {key!r}: allowed keys are {allowed}')
        changes[group][key] = value
    return RobotConfig(**{g: replace(getattr(base, g), **changes[g]) if changes[g]
                          else getattr(base, g) for g in _GROUPS})


def yaml_problem(exc: yaml.YAMLError) -> str:
    """Where and what a YAML error is, on one line: ' at line 3: found ...'."""
    mark = getattr(exc, 'problem_mark', None)
    at = f' at line {mark.line + 1}' if mark is not None else ''
    return f'{at}: ' + ' '.join(str(getattr(exc, 'problem', None) or exc).split())


def load_flat(path: str | Path) -> dict:
    """The flat YAML mapping of parameter names to values in ``path`` (empty file: {})."""
    with open(path, encoding='utf-8') as fh:
        data = yaml.safe_load(fh)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f'{path}: expected a mapping of parameter names to values, got '
                         f'{type(data).__name__}')
    return data


def load_config(path: str | Path, base: RobotConfig | None = None) -> RobotConfig:
    """Read a flat YAML mapping of parameters (see ``config_from_dict``)."""
    return config_from_dict(load_flat(path), base)


def save_config(cfg: RobotConfig, path: str | Path) -> None:
    """Write every parameter of ``cfg`` as a flat YAML mapping that ``load_config`` reads."""
    text = yaml.safe_dump(config_to_dict(cfg), sort_keys=False, default_flow_style=False)
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('# swarm_robot RobotConfig, flat; read with '
                 'swarm_robot.core.params.load_config\n')
        fh.write(text)


def robot_table() -> str:
    """The markdown table of every robot parameter with both presets' values (docs)."""
    columns = {f'`{name}`': config_to_dict(preset(name)) for name in PRESETS}
    return spec_table(param_specs(), columns=columns)


def main(argv=None) -> int:
    """``python -m swarm_robot.core.params --markdown``: print the robot parameter table."""
    import argparse
    p = argparse.ArgumentParser(prog='python -m swarm_robot.core.params',
                                description='Print the robot parameters as a markdown table '
                                            '(every spec, both presets).')
    p.add_argument('--markdown', action='store_true', required=True)
    p.parse_args(argv)
    print(robot_table(), end='')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
