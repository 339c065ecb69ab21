"""System tier: the dashboard page in a real headless Chromium, during a live trial and replaying
its bag. The checks read the page itself (``window.dashboardProbe()``): where it drew each robot
(canvas coordinates mapped back to arena metres), the colour of the canvas pixel at each robot's
centre, and the clock it shows. Screenshots and the probes go into the test's output folder.

Needs Debian's chromium (scripts/setup.sh installs it when run as root); without it the tests
fail and say so (tests/chromium.py).
"""

import json
import math
import os
from pathlib import Path
import re
import time

from chromium import Browser, find_chromium
from procs import read_bag, ROOT, wait_until
import pytest

pytestmark = [pytest.mark.system, pytest.mark.slow]
SCRIPT = ROOT / 'scripts' / 'run_trial.sh'
FAST = ROOT / 'tests' / 'data' / 'fast_params.yaml'
ROBOTS = 4
TOL_M = 0.01           # drawn position vs /sim/poses
ROBOT_RADIUS_M = 0.0325


def expected_rgb(p: float) -> tuple:
    """The colour scale, written out: red (214, 39, 40) at p = 0 to blue (31, 119, 180) at 1."""
    return (214 + (31 - 214) * p, 39 + (119 - 39) * p, 40 + (180 - 40) * p)


def probe(browser):
    return browser.evaluate('window.dashboardProbe ? window.dashboardProbe() : null')


def stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def poses_by_stamp(msgs) -> dict:
    return {round(stamp_s(m.header.stamp), 6): m for m in msgs['/sim/poses']}


def check_positions(pr, by_stamp) -> int:
    """Every drawn robot within TOL_M of /sim/poses at the stamp the page drew; returns how
    many robots were compared."""
    msg = by_stamp[round(pr['poses_t'], 6)]
    n = 0
    for r in pr['robots']:
        p = msg.poses[r['id'] - 1].position
        assert math.hypot(r['x'] - p.x, r['y'] - p.y) <= TOL_M, (pr['poses_t'], r, p)
        n += 1
    return n


def check_colours(pr, msgs) -> int:
    """Every drawn robot's centre pixel has its belief's colour, and that belief is the one its
    /robot_<i>/state carried at the stamp shown; robots overlapping another are skipped."""
    n = 0
    for r in pr['robots']:
        if r['belief'] is None:
            continue
        states = {round(stamp_s(s.header.stamp), 6): s for s in msgs[f'/robot_{r["id"]}/state']}
        st = states[round(r['state_t'], 6)]
        assert r['belief'] == pytest.approx(st.belief, abs=1e-6)
        assert r['decision'] == st.decision
        if any(o is not r and math.hypot(o['x'] - r['x'], o['y'] - r['y'])
               < 2.2 * ROBOT_RADIUS_M for o in pr['robots']):
            continue
        want = expected_rgb(r['belief'])
        assert all(abs(a - b) <= 2 for a, b in zip(r['rgb'], want)), (r, want)
        n += 1
    return n


@pytest.fixture(scope='module')
def live(tmp_path_factory, request):
    """A short trial with --dashboard; the page is probed while it runs."""
    from procs import Procs

    find_chromium()
    out_dir = tmp_path_factory.mktemp('dashboard_live')
    trial = out_dir / 'trial'
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    procs = Procs()
    probes = []
    try:
        run = procs.start(['bash', str(SCRIPT), '--out', str(trial), '--strategy', 'soft',
                           '--fill', '0.48', '--seed', '7', '--robots', str(ROBOTS),
                           '--t-end', '60', '--rtf', '2', '--params', str(FAST),
                           '--dashboard-port', '0'], env=env)
        log = trial / 'logs' / 'dashboard.log'
        url = None

        def have_url():
            nonlocal url
            m = log.is_file() and re.search(r'serving the dashboard on (http://\S+)',
                                            log.read_text())
            url = m.group(1) if m else None
            return url is not None
        assert wait_until(have_url, 180), f'no dashboard URL in {log}'
        browser = Browser(url, procs, out_dir)
        # the page shows the trial once the sim runs and the robots have sent states
        assert wait_until(lambda: (lambda p: p and p['sim_s'] and len(p['robots']) == ROBOTS
                                   and all(r['belief'] is not None for r in p['robots']))(
                                       probe(browser)), 180, interval=0.5)
        while run.poll() is None and len(probes) < 12:
            pr = probe(browser)
            if pr['robots'] and pr['poses_t'] is not None:
                probes.append(pr)
            if len(probes) == 3:
                browser.screenshot(out_dir / 'live.png')
            time.sleep(0.7)
        browser.close()
        stdout, stderr = run.communicate(timeout=300)
    finally:
        procs.stop_all()
    (out_dir / 'live_probes.json').write_text(json.dumps(probes, indent=1))
    print(f'dashboard test output: {out_dir}')
    return out_dir, trial, probes, run.returncode, stderr


def test_live_page_draws_the_trial(live):
    out_dir, trial, probes, rc, stderr = live
    assert rc == 0, stderr[-3000:]
    assert (out_dir / 'live.png').stat().st_size > 10_000
    assert len(probes) >= 5, 'the trial ended before the page could be probed five times'
    _, msgs, _ = read_bag(trial / 'bag')
    by_stamp = poses_by_stamp(msgs)
    assert sum(check_positions(pr, by_stamp) for pr in probes) >= 5 * ROBOTS
    assert sum(check_colours(pr, msgs) for pr in probes) >= 5
    clocks = [pr['sim_s'] for pr in probes]
    assert all(b >= a for a, b in zip(clocks, clocks[1:])) and clocks[-1] > clocks[0] + 1.0
    assert all(pr['mode'] == 'live' and pr['connected'] for pr in probes)
    assert probes[-1]['arena']['vibrating'] == list(msgs['/arena'][0].vibrating)
    assert probes[-1]['rtf'] > 0
    # run_trial.sh showed trial_monitor's status line
    assert re.search(r'run_trial: sim [\d.]+ s, rtf [\d.-]+, decided \d/4', stderr)


def test_bag_replay_page(live, procs):
    out_dir, trial, _, _, _ = live
    _, msgs, _ = read_bag(trial / 'bag')
    by_stamp = poses_by_stamp(msgs)
    srv = procs.start(['swarm-analysis', 'dashboard', '--bag', str(trial / 'bag'), '--port',
                       '0', '--speed', '4'])
    url = srv.stdout.readline().strip()
    assert url.startswith('http://127.0.0.1:'), srv.stderr.read()
    browser = Browser(url, procs, out_dir / 'replay')
    try:
        assert wait_until(lambda: (lambda p: p and p['mode'] == 'replay' and p['robots'])(
            probe(browser)), 120, interval=0.3)
        first = probe(browser)
        assert wait_until(lambda: probe(browser)['sim_s'] > first['sim_s'] + 1.0, 60, 0.3)
        assert probe(browser)['replay']['speed'] == 4.0
        # seek, then pause: the clock shows the seek time and stays
        # hundredths of 3: away from a tie, where Python's and JavaScript's rounding to
        # tenths differ (17.25 is 't = 17.2 s' here, 't = 17.3 s' in the page)
        t_seek = round(round(first['replay']['t0'] + 0.6 * (first['replay']['t1']
                                                              - first['replay']['t0']), 1)
                       + 0.03, 2)
        browser.evaluate('window.dashboardSend("pause")')
        browser.evaluate(f'window.dashboardSend("seek", {t_seek})')
        assert wait_until(lambda: (lambda p: p['sim_s'] == pytest.approx(t_seek)
                                   and not p['replay']['playing'])(probe(browser)), 30, 0.3)
        time.sleep(1.0)
        paused = probe(browser)
        assert paused['sim_s'] == pytest.approx(t_seek)
        assert paused['clock_text'] == f't = {t_seek:.1f} s'
        assert check_positions(paused, by_stamp) == ROBOTS
        assert check_colours(paused, msgs) >= 1
        browser.screenshot(out_dir / 'replay.png')
        # speed and play again
        browser.evaluate('window.dashboardSend("speed", 16)')
        browser.evaluate('window.dashboardSend("play")')
        assert wait_until(lambda: (lambda p: p['replay']['speed'] == 16.0
                                   and p['sim_s'] > t_seek + 2.0)(probe(browser)), 30, 0.3)
        later = probe(browser)
        assert check_positions(later, by_stamp) == ROBOTS
    finally:
        browser.close()
    assert (out_dir / 'replay.png').stat().st_size > 10_000
    Path(out_dir / 'replay_probe.json').write_text(json.dumps(paused, indent=1))
