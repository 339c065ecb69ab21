"""Parameter dataclasses: defaults, validation messages, presets, flat dict and YAML."""

from dataclasses import fields, FrozenInstanceError

import pytest

from swarm_robot.core.params import (
    config_from_dict,
    config_to_dict,
    DecisionParams,
    load_config,
    param_specs,
    preset,
    ReceiveParams,
    RobotConfig,
    save_config,
    SensingParams,
    StrategyParams,
    WalkParams,
)

CONTRACT_PAPER = {
    'gamma0_ms': 7565.0, 'gamma_ms': 15000.0, 'tau_ms': 2025.0, 'theta_c_mm': 50.0,
    'pause_ms': 500.0, 'run_clamp': 'clamp', 'run_min_s': 1.0, 'run_max_s': 30.0,
    'ca_in_tau': True, 'pause_in_tau': True, 'speed_mps': 0.05, 'turn_rate_rad_s': 4.0,
    'theta_o': 85, 'p_c': 0.95, 'alpha0': 1.0, 'beta0': 1.0,
    'theta_o_counts_received': False, 'decide_on_own_sample_only': True,
    'accuracy_at': 'end',
    'strategy': 'soft', 'eta': 1000.0, 'k': 2.0,
    'theta_e': 1.55, 'hp_a1': 0.20, 'hp_a2': 0.60, 'hp_a3': -0.60, 'rate_hz': 350.0,
    'window_s': 0.5, 'policy': 'all', 'depth': 3,
}

CONTRACT_RUGBOTSIM = {
    'theta_o_counts_received': True, 'decide_on_own_sample_only': True, 'ca_in_tau': True,
    'gamma0_ms': 7860.0, 'gamma_ms': 10725.0, 'tau_ms': 3778.0, 'theta_c_mm': 55.0,
    'theta_o': 381, 'eta': 1500.0, 'k': 2.0, 'theta_e': 1.33,
}


def test_paper_defaults_are_the_contract():
    d = config_to_dict(preset('paper'))
    for key, value in CONTRACT_PAPER.items():
        assert d[key] == value, key
    assert config_to_dict(RobotConfig()) == d
    # additions beyond the contract, with the paper's reading as default
    assert d['turn_in_tau'] is True and d['tau_reset_on_turn'] is False
    assert d['soft_revises'] is True and d['read_per'] == 'sample'


def test_rugbotsim_preset():
    d = config_to_dict(preset('rugbotsim'))
    for key, value in CONTRACT_RUGBOTSIM.items():
        assert d[key] == value, key
    # read from the authors' code (see docs/algorithm.md)
    assert d['turn_in_tau'] is False and d['tau_reset_on_turn'] is True
    assert d['soft_revises'] is False and d['pause_ms'] == 1000.0
    assert d['pause_in_tau'] is False and d['accuracy_at'] == 'decision'
    with pytest.raises(ValueError, match="preset='webots' is not allowed"):
        preset('webots')


@pytest.mark.parametrize('cls,kwargs,message', [
    (WalkParams, {'tau_ms': -5}, 'tau_ms=-5 is out of range: must be in [1, 1e6]'),
    (WalkParams, {'gamma0_ms': 2e6}, 'gamma0_ms=2e6 is out of range: must be in [0, 1e6]'),
    (WalkParams, {'theta_c_mm': float('nan')}, 'theta_c_mm=nan is out of range'),
    (WalkParams, {'speed_mps': 0.0}, 'speed_mps=0 is out of range: must be in (0, 1]'),
    (WalkParams, {'run_clamp': 'wrap'},
     "run_clamp='wrap' is not allowed: must be one of 'clamp', 'abs', 'redraw'"),
    (WalkParams, {'ca_in_tau': 1}, 'ca_in_tau=1 is not allowed: must be a bool'),
    (WalkParams, {'run_min_s': 5.0, 'run_max_s': 2.0},
     'run_max_s=2 is out of range: must be in [run_min_s=5, 1e5]'),
    (WalkParams, {'pause_ms': '500'}, "pause_ms='500' is not allowed: must be a number"),
    (DecisionParams, {'theta_o': 85.5}, 'theta_o=85.5 is not allowed: must be an integer'),
    (DecisionParams, {'theta_o': -1}, 'theta_o=-1 is out of range: must be in [0, 1e9]'),
    (DecisionParams, {'p_c': 0.4}, 'p_c=0.4 is out of range: must be in [0.5, 1]'),
    (DecisionParams, {'alpha0': 0.0}, 'alpha0=0 is out of range: must be in (0, 1e6]'),
    (DecisionParams, {'theta_o': True}, 'theta_o=True is not allowed: must be a number'),
    (StrategyParams, {'strategy': 'negative'}, "strategy='negative' is not allowed"),
    (StrategyParams, {'eta': -1.0}, 'eta=-1 is out of range: must be in [0, 1e9]'),
    (SensingParams, {'hp_a1': 1.0}, 'hp_a1=1 is out of range: must be in (-1, 1)'),
    (SensingParams, {'window_s': 0.001}, 'window_s=0.001 is out of range'),
    (ReceiveParams, {'policy': 'fifo'}, "policy='fifo' is not allowed"),
    (ReceiveParams, {'depth': 0}, 'depth=0 is out of range: must be in [1, 4096]'),
])
def test_bad_values_name_parameter_value_and_range(cls, kwargs, message):
    with pytest.raises(ValueError) as err:
        cls(**kwargs)
    assert str(err.value).startswith(message), str(err.value)


def test_values_are_normalised():
    w = WalkParams(tau_ms=2000, gamma_ms=0)
    assert isinstance(w.tau_ms, float) and w.tau_ms == 2000.0 and w.tau_s == 2.0
    d = DecisionParams(theta_o=85.0)
    assert isinstance(d.theta_o, int) and d.theta_o == 85


def test_frozen():
    with pytest.raises(FrozenInstanceError):
        WalkParams().tau_ms = 3.0
    with pytest.raises(ValueError, match='walk='):
        RobotConfig(walk=DecisionParams())


def test_flat_names_are_unique_and_described():
    names = [f.name for cls in (WalkParams, DecisionParams, StrategyParams, SensingParams,
                                ReceiveParams) for f in fields(cls)]
    assert len(names) == len(set(names))
    specs = param_specs()
    assert sorted(specs) == sorted(names)
    assert all(spec.description for spec in specs.values())


def test_from_dict_overrides_and_rejects_unknown_keys():
    cfg = config_from_dict({'tau_ms': 1500, 'strategy': 'positive', 'policy': 'fifo3'})
    assert cfg.walk.tau_ms == 1500.0 and cfg.strategy.strategy == 'positive'
    assert cfg.receive.policy == 'fifo3' and cfg.decision == DecisionParams()
    with pytest.raises(ValueError) as err:
        config_from_dict({'tau': 1500})
    msg = str(err.value)
    assert "unknown parameter 'tau'" in msg and 'tau_ms' in msg and 'theta_o' in msg
    cfg = config_from_dict({'preset': 'rugbotsim', 'eta': 900.0})
    assert cfg.decision.theta_o == 381 and cfg.strategy.eta == 900.0
    with pytest.raises(ValueError, match='p_c=2'):
        config_from_dict({'p_c': 2})


@pytest.mark.parametrize('name', ['paper', 'rugbotsim'])
def test_yaml_round_trip(tmp_path, name):
    cfg = config_from_dict({'eta': 1234.5678, 'theta_o': 90}, preset(name))
    path = tmp_path / 'robot.yaml'
    save_config(cfg, path)
    assert load_config(path) == cfg
    text = path.read_text()
    assert 'eta: 1234.5678' in text and 'ca_in_tau:' in text


def test_yaml_partial_and_errors(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('preset: rugbotsim\ntau_ms: 2500\n')
    cfg = load_config(path)
    assert cfg.walk.tau_ms == 2500.0 and cfg.walk.gamma0_ms == 7860.0
    path.write_text('')
    assert load_config(path) == preset('paper')
    path.write_text('- 1\n- 2\n')
    with pytest.raises(ValueError, match='mapping'):
        load_config(path)
    path.write_text('theta_c_mm: -3\n')
    with pytest.raises(ValueError, match='theta_c_mm=-3 is out of range'):
        load_config(path)
