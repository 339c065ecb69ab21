"""One parameter system: the docs' tables are the specs', and a quantity has one bound."""

from procs import ROOT
import pytest

from swarm_analysis import param_docs
from swarm_analysis.launch_params import TRIAL_SPECS
from swarm_analysis.node_params import MONITOR_SPECS
from swarm_robot.core.params import DROP_PROB, N_ROBOTS, param_specs, SEED
from swarm_robot.node_params import ROBOT_NODE_SPECS
from swarm_robot.roster import load_roster
from swarm_sim.core import protocol
from swarm_sim.core.radio import RadioParams
from swarm_sim.core.world import WorldConfig
from swarm_sim.node_params import SIM_NODE_SPECS, VIRTUAL_SWARM_SPECS


def test_the_docs_tables_are_generated_from_the_specs(capsys):
    code = param_docs.main(['--root', str(ROOT), '--check'])
    assert code == 0, capsys.readouterr().err
    text = (ROOT / 'docs' / 'parameters.md').read_text()
    made = param_docs.tables()
    for name in ('sim_node', 'radio', 'world', 'trial_monitor', 'run_trial', 'radio_bridge'):
        assert made[name] in text, name
    assert made['robot'] in (ROOT / 'docs' / 'algorithm.md').read_text()


def test_a_stale_table_is_found_and_rewritten():
    made = {'radio': '| x |\n'}
    stale = 'a\n<!-- params:radio -->\n| old |\n<!-- /params -->\nb\n'
    fresh = 'a\n<!-- params:radio -->\n| x |\n<!-- /params -->\nb\n'
    assert param_docs.render(stale, made) == fresh
    with pytest.raises(ValueError, match="unknown parameter table 'radios'"):
        param_docs.render('<!-- params:radios -->\n<!-- /params -->', made)


def test_a_table_row_shows_the_spec():
    # hand-written expectation for one row of each kind
    rows = param_docs.tables()['sim_node'].splitlines()
    assert '| `n_robots` | int | 5 | [1, 250] |' in '\n'.join(rows)
    assert '| `lockstep` | bool | false | true \\| false |' in '\n'.join(rows)
    assert ("| `sensor` | string | `'ideal'` | `accelerometer` \\| `gamma` \\| `ideal` |"
            in '\n'.join(rows))
    assert ("| `sensor` | string | `'ideal'` | `ideal` \\| `accelerometer` |"
            in param_docs.tables()['virtual_swarm'])
    radio = param_docs.tables()['radio']
    assert '| `range_m` | double | inf | (0, inf] |' in radio


def bounds(spec):
    return spec.kind, spec.lo, spec.hi, spec.lo_open, spec.hi_open


def test_one_bound_per_quantity():
    n = bounds(N_ROBOTS)
    assert n == ('int', 1, 250, False, False)
    assert N_ROBOTS.hi == protocol.MAX_ROBOT_ID  # every robot has an id on the radio
    for specs in (WorldConfig.SPECS, SIM_NODE_SPECS, VIRTUAL_SWARM_SPECS,
                  protocol.BridgeParams.SPECS, TRIAL_SPECS):
        assert bounds(specs['n_robots']) == n
    for specs in (SIM_NODE_SPECS, VIRTUAL_SWARM_SPECS):
        assert bounds(specs['dt']) == bounds(WorldConfig.SPECS['dt']) == ('float', 0.001, 0.2,
                                                                          False, False)
        assert bounds(specs['fill']) == bounds(WorldConfig.SPECS['fill'])
    for specs in (ROBOT_NODE_SPECS, SIM_NODE_SPECS, VIRTUAL_SWARM_SPECS, MONITOR_SPECS,
                  TRIAL_SPECS):
        assert bounds(specs['seed']) == bounds(SEED)
    assert bounds(ROBOT_NODE_SPECS['drop_prob']) == bounds(RadioParams.SPECS['drop_prob']) \
        == bounds(DROP_PROB) == bounds(TRIAL_SPECS['drop_prob'])
    # every robot parameter is one spec (names unique across the groups)
    assert len(param_specs()) == len(set(param_specs()))


@pytest.mark.parametrize('make', [
    lambda: WorldConfig(n_robots=251),
    lambda: protocol.BridgeParams(n_robots=251),
    lambda: load_roster(None, n_robots=251),
])
def test_every_configuration_rejects_the_same_value(make):
    with pytest.raises(ValueError, match=r'n_robots=251 is out of range: must be in \[1, 250\]'):
        make()
