"""Config: the YAML file equals the defaults, round trips, and errors name the key."""

import csv
from dataclasses import replace

import pytest
import yaml

from swarm_analysis.core.data import real_calibration_dir
from swarm_tracker.core.config import (
    config_from_dict,
    config_to_dict,
    load_config,
    save_config,
    SOURCE_CONFIG_PATH,
    TrackerConfig,
    TrackingParams,
    with_robots,
)

REAL = real_calibration_dir() / 'CAL_1.csv'


def test_packaged_yaml_equals_the_dataclass_defaults():
    assert SOURCE_CONFIG_PATH.is_file()
    assert load_config(SOURCE_CONFIG_PATH) == TrackerConfig()
    assert load_config() == TrackerConfig()


def test_default_robot_markers_are_those_of_the_real_data():
    pairs = set()
    with REAL.open() as fh:
        for i, row in enumerate(csv.DictReader(fh)):
            pairs.add((int(row['ROV Number']), int(float(row['Marker ID']))))
            if i > 2000:
                break
    assert dict(sorted(pairs)) == {1: 10, 2: 11, 3: 6, 4: 39, 5: 14}
    assert dict(TrackerConfig().robot_markers.ids) == dict(sorted(pairs))


def test_save_load_round_trip(tmp_path):
    cfg = with_robots(TrackerConfig(), {1: 20, 7: 21})
    cfg = replace(cfg, tracking=TrackingParams(max_speed_mps=0.2, reacquire_frames=3))
    p = tmp_path / 'a.yaml'
    save_config(cfg, p)
    assert load_config(p) == cfg
    assert config_from_dict(config_to_dict(cfg)) == cfg
    assert cfg.robot_numbers == (1, 7)


@pytest.mark.parametrize('data, key', [
    ({'tracking': {'max_speed_mps': -1}}, 'tracking.max_speed_mps'),
    ({'tracking': {'max_sped': 1}}, 'tracking.max_sped'),
    ({'arena': {'tiles_per_side': 0}}, 'arena.tiles_per_side'),
    ({'arena': 3}, 'arena'),
    ({'corner_markers': {'markers': [{'id': 0, 'x': 'a', 'y': 0.0}]}},
     'corner_markers.markers[0].x'),
    ({'corner_markers': {'min_visible': 9}}, 'corner_markers.min_visible'),
    ({'robot_markers': {'ids': {1: 60}}}, 'robot_markers.ids'),
    ({'robot_markers': {'ids': {1: 0}}}, 'robot_markers.ids'),
    ({'robot_markers': {'ids': {1: 5, 2: 5}}}, 'robot_markers.ids'),
    ({'robot_markers': {'size_m': 0}}, 'robot_markers.size_m'),
    ({'detection': {'corner_refinement': 'magic'}}, 'detection.corner_refinement'),
    ({'detection': {'adaptive_win_max': 3}}, 'detection.adaptive_win_max'),
    ({'camera': {'focal_px': -3}}, 'camera.focal_px'),
    ({'dictionary': 'DICT_9X9'}, 'dictionary'),
    ({'colour': 'red'}, 'colour'),
])
def test_errors_name_the_file_and_key(tmp_path, data, key):
    p = tmp_path / 'bad.yaml'
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError) as err:
        load_config(p)
    msg = str(err.value)
    assert msg.startswith(f'{p}: {key}'), msg


def test_value_errors_state_the_allowed_range():
    with pytest.raises(ValueError, match=r'max_age_s=0 is out of range: must be in \(0, 1e\+06\]'):
        TrackingParams(max_age_s=0)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(FileNotFoundError, match='nope.yaml'):
        load_config(tmp_path / 'nope.yaml')
    p = tmp_path / 'x.yaml'
    p.write_text('a: [1, 2\n')
    with pytest.raises(ValueError, match='not valid YAML'):
        load_config(p)
