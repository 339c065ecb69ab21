"""swarm_analysis.launch_params: the options of run_trial.sh / run_experiment.sh, resolved."""

import subprocess
import sys

import pytest
import yaml

from swarm_analysis import launch_params as lp
from swarm_robot.core.params import config_to_dict, preset, save_config

BASE = ['--fill', '0.48', '--seed', '3', '--robots', '2']


def ros_params(out):
    data = yaml.safe_load((out / 'params.yaml').read_text())
    return data['/**']['ros__parameters']


def run(tmp_path, *args, name='t'):
    out = tmp_path / name
    values = lp.trial([*BASE, '--out', str(out), *args])
    return values, ros_params(out)


def test_the_preset_supplies_every_robot_value(tmp_path):
    values, p = run(tmp_path, '--preset', 'rugbotsim')
    # rugbotsim's eta is 1500 (PAPER.md), not the paper's 1000
    assert p['eta'] == 1500.0 and values['ETA'] == '1500.0'
    assert p['preset'] == 'rugbotsim' and p['strategy'] == 'soft'
    rug = config_to_dict(preset('rugbotsim'))
    assert {k: p[k] for k in rug} == rug
    assert p['use_sim_time'] is True and p['seed'] == 3 and p['n_robots'] == 2
    assert p['fill'] == 0.48 and p['t_end'] == 1200.0 and p['drop_prob'] == 0.0
    assert p['sensor'] == 'ideal' and p['lockstep'] is False
    _, p = run(tmp_path, name='paper')
    assert p['eta'] == 1000.0 and p['preset'] == 'paper'


def test_doubles_are_written_as_doubles(tmp_path):
    # ROS refuses an integer for a double parameter: eta 1500 must be written 1500.0
    _, p = run(tmp_path, '--eta', '1500', '--t-end', '20', '--loss', '0')
    text = (tmp_path / 't' / 'params.yaml').read_text()
    assert 'eta: 1500.0\n' in text and 't_end: 20.0\n' in text and 'drop_prob: 0.0\n' in text
    assert isinstance(p['theta_o'], int) and isinstance(p['tau_ms'], float)


def test_precedence_preset_then_file_then_flag(tmp_path):
    f = tmp_path / 'over.yaml'
    f.write_text('preset: rugbotsim\ntau_ms: 900.0\ntheta_o: 12\n')
    _, p = run(tmp_path, '--params', str(f), '--eta', '700')
    assert p['preset'] == 'rugbotsim'          # from the file
    assert p['tau_ms'] == 900.0 and p['theta_o'] == 12   # the file over the preset
    assert p['eta'] == 700.0                   # a flag the file does not set
    assert p['gamma0_ms'] == 7860.0            # the rest from the file's preset


def test_a_full_pso_dump_with_agreeing_flags(tmp_path):
    f = tmp_path / 'best_params.yaml'
    save_config(preset('paper'), f)            # what swarm-analysis pso writes
    _, p = run(tmp_path, '--params', str(f), '--strategy', 'soft', '--eta', '1000')
    assert p['strategy'] == 'soft' and p['eta'] == 1000.0


@pytest.mark.parametrize('flags,message', [
    (['--eta', '1500'], '--eta 1500 conflicts with eta: 1000.0 in best_params.yaml'),
    (['--strategy', 'none'], '--strategy none conflicts with strategy: soft in '
                             'best_params.yaml'),
    (['--preset', 'rugbotsim'], None),        # the dump has no preset key: no conflict
])
def test_a_flag_that_disagrees_with_the_file_is_an_error(tmp_path, flags, message):
    f = tmp_path / 'best_params.yaml'
    save_config(preset('paper'), f)
    if message is None:
        _, p = run(tmp_path, '--params', str(f), *flags)
        assert p['preset'] == 'rugbotsim' and p['eta'] == 1000.0  # the file's value
        return
    with pytest.raises(lp.UsageError) as e:
        run(tmp_path, '--params', str(f), *flags)
    assert str(e.value) == message


def test_trial_keys_in_the_file_conflict_too(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('preset: paper\nfill: 0.8\n')
    with pytest.raises(lp.UsageError, match=r'^--fill 0.48 conflicts with fill: 0.8 in p.yaml$'):
        run(tmp_path, '--params', str(f))
    with pytest.raises(lp.UsageError, match=r'^--preset rugbotsim conflicts with preset: '
                                            r'paper in p.yaml$'):
        lp.trial(['--seed', '1', '--robots', '2', '--preset', 'rugbotsim', '--params', str(f),
                  '--out', str(tmp_path / 'x')])


def test_sensor_and_lockstep_are_trial_keys(tmp_path):
    _, p = run(tmp_path, '--sensor', 'gamma', '--lockstep')
    assert p['sensor'] == 'gamma' and p['lockstep'] is True
    f = tmp_path / 'p.yaml'
    f.write_text('lockstep: false\nsensor: accelerometer\n')
    with pytest.raises(lp.UsageError, match=r'^--lockstep conflicts with lockstep: false in '
                                            r'p.yaml$'):
        run(tmp_path, '--params', str(f), '--lockstep', name='x')
    values, p = run(tmp_path, '--params', str(f), name='y')
    assert p['sensor'] == 'accelerometer' and values['SENSOR'] == 'accelerometer'
    with pytest.raises(lp.UsageError, match="sensor 'gamma' is not allowed with --backend "
                                            'bridge: use ideal, accelerometer'):
        run(tmp_path, '--sensor', 'gamma', '--backend', 'bridge', name='z')


def test_a_trials_own_params_yaml_is_a_params_file(tmp_path):
    run(tmp_path, '--preset', 'rugbotsim', '--eta', '2000', name='first')
    again = tmp_path / 'first' / 'params.yaml'
    _, p = lp.trial(['--params', str(again), '--out', str(tmp_path / 'second')]), None
    p = ros_params(tmp_path / 'second')
    assert p['eta'] == 2000.0 and p['seed'] == 3 and p['n_robots'] == 2


@pytest.mark.parametrize('text,message', [
    ('tau_ms: [1, 2\n', 'is not valid YAML at line 2'),
    ('- 1\n- 2\n', 'expected a mapping of parameter names to values, got list'),
    ('tua_ms: 5\n', "unknown parameter 'tua_ms': allowed are preset, gamma0_ms"),
    ('tau_ms: -5\n', 'tau_ms=-5 is out of range: must be in [1, 1e6]'),
    ('strategy: bold\n', "strategy='bold' is not allowed"),
    ('preset: webots\n', "preset='webots' is not allowed: must be one of 'paper', "
                         "'rugbotsim'"),
])
def test_a_bad_params_file_is_named(tmp_path, text, message):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    with pytest.raises(lp.UsageError) as e:
        run(tmp_path, '--params', str(f))
    assert message in str(e.value)
    assert 'bad.yaml' in str(e.value)
    assert '\n' not in str(e.value)


def test_a_missing_params_file_is_named(tmp_path):
    with pytest.raises(lp.UsageError, match=r"--params '.*nope.yaml': cannot read it: No such "
                                            'file'):
        run(tmp_path, '--params', str(tmp_path / 'nope.yaml'))


@pytest.mark.parametrize('args,message', [
    (['--fill'], 'argument --fill: expected one argument'),
    (['--seed'], 'argument --seed: expected one argument'),
    (['--out'], 'argument --out: expected one argument'),
    (['--eta', '--lockstep'], 'argument --eta: expected one argument'),
    (['--bogus'], 'unrecognized arguments: --bogus'),
    (['--robots', '300'], "--robots '300' is not allowed: must be in [1, 250]"),
    (['--fill', '1.5'], "--fill '1.5' is not allowed: must be in [0, 1]"),
    (['--seed', '-1'], "--seed '-1' is not allowed: must be in [0, 2^62]"),
    (['--eta', 'x'], "--eta 'x' is not allowed: must be a number in [0, 1e9]"),
    (['--strategy', 'bold'], "--strategy 'bold' is not allowed: must be one of 'none', "
                             "'positive', 'soft'"),
    (['--backend', 'ros1'], "--backend 'ros1' is not allowed: use sim or bridge"),
    (['--world', 'w.txt'], '--port, --world and --radio-loss need --backend bridge'),
])
def test_a_bad_option_is_one_line(tmp_path, args, message):
    argv = [*BASE, '--out', str(tmp_path / 'o')]
    # the option under test last, so that one given without its value is really last
    flags = dict(zip(argv[::2], argv[1::2]))
    for a in args:
        flags.pop(a, None)
    argv = [x for kv in flags.items() for x in kv] + args
    with pytest.raises(lp.UsageError) as e:
        lp.trial(argv)
    assert message in str(e.value)


def test_a_required_value_is_named(tmp_path):
    with pytest.raises(lp.UsageError, match=r'^--fill F is required \(or fill: in the '
                                            r'--params file\)$'):
        lp.trial(['--seed', '1', '--robots', '2', '--out', str(tmp_path / 'o')])


def test_the_command_prints_shell_assignments_or_one_line(tmp_path):
    out = tmp_path / 'cmd'
    r = subprocess.run([sys.executable, '-m', 'swarm_analysis.launch_params', 'trial', *BASE,
                        '--preset', 'rugbotsim', '--out', str(out)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assigned = dict(line.split('=', 1) for line in r.stdout.splitlines())
    assert assigned['ETA'] == '1500.0' and assigned['ROBOTS'] == '2'
    assert assigned['OUT'] == str(out.resolve())
    r = subprocess.run([sys.executable, '-m', 'swarm_analysis.launch_params', 'trial', *BASE,
                        '--out', str(out), '--t-end'], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and r.stdout == ''
    assert r.stderr == 'run_trial: argument --t-end: expected one argument\n'


def test_experiment_checks_what_it_passes_on_for_every_strategy(tmp_path):
    v = lp.experiment(['--trials', '2', '--eta', '1500', '--t-end', '20'])
    assert v['TRIALS'] == '2' and v['STRATEGIES'] == 'none positive soft'
    assert v['PASS'] == ['--eta', '1500', '--t-end', '20']
    f = tmp_path / 'best_params.yaml'
    save_config(preset('paper'), f)  # strategy: soft in the file
    with pytest.raises(lp.UsageError, match=r'^--strategy none conflicts with strategy: soft'):
        lp.experiment(['--trials', '1', '--params', str(f)])
    assert lp.experiment(['--trials', '1', '--strategies', 'soft', '--params', str(f)])
    with pytest.raises(lp.UsageError, match='argument --trials: expected one argument'):
        lp.experiment(['--trials'])
    with pytest.raises(lp.UsageError, match='argument --fill: expected one argument'):
        lp.experiment(['--trials', '1', '--fill'])
    with pytest.raises(lp.UsageError, match='--strategy is set by run_experiment.sh'):
        lp.experiment(['--trials', '1', '--strategy', 'soft'])


def test_start_up_waits_grow_with_the_swarm_and_can_be_set(tmp_path):
    """The sim's wait for the robots (30 + 3 s per robot) and the monitor's start-up limit
    (max(120, 60 + 6 s per robot): it starts before every robot process) scale with N;
    --startup-timeout sets both."""
    v, _ = run(tmp_path, name='two')                                     # 2 robots
    assert (v['WAIT_FOR_ROBOTS_S'], v['STARTUP_TIMEOUT_S']) == ('36.0', '120.0')
    v = lp.trial(['--fill', '0.48', '--seed', '3', '--robots', '50', '--out',
                  str(tmp_path / 'fifty')])
    assert (v['WAIT_FOR_ROBOTS_S'], v['STARTUP_TIMEOUT_S']) == ('180.0', '360.0')
    v, _ = run(tmp_path, '--startup-timeout', '600', name='set')
    assert (v['WAIT_FOR_ROBOTS_S'], v['STARTUP_TIMEOUT_S']) == ('600.0', '600.0')
    with pytest.raises(lp.UsageError, match="--startup-timeout '0' is not allowed"):
        run(tmp_path, '--startup-timeout', '0', name='bad')
