"""The dashboard's ROS-free core: message -> event, the trial view, replay, markers, server."""

import asyncio
import json
import math
from types import SimpleNamespace as N
import urllib.error
import urllib.request

import pytest

from swarm_analysis.core import dashboard as d
from swarm_analysis.core.dashboard_server import DashboardServer, dumps


def stamp(t):
    return N(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def arena(vib=None, n=5):
    vib = [1] + [0] * (n * n - 1) if vib is None else vib
    return N(size_m=1.0, tiles_per_side=n, vibrating=vib, fill=sum(vib) / len(vib), seed=4)


def pose(x, y, yaw):
    return N(position=N(x=x, y=y, z=0.0),
             orientation=N(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def poses(t, *xyyaw):
    return N(header=N(stamp=stamp(t)), poses=[pose(*p) for p in xyyaw])


def state(rid, t, p, dec=-1, dtime=math.nan):
    return N(robot_id=rid, header=N(stamp=stamp(t)), belief=p, decision=dec,
             decision_time=dtime, alpha=2.0, beta=3.0, own_observations=4, msgs_sent=5,
             msgs_received=6)


def opinion(t, sender, seq, value=1, kind=2):
    return N(stamp=stamp(t), sender_id=sender, seq=seq, value=value, kind=kind)


# messages -> events ---------------------------------------------------------------------------

@pytest.mark.parametrize('yaw', [0.0, 0.5, 2.5, -3.0, math.pi / 2])
def test_yaw_of_quaternion_about_z(yaw):
    assert d.yaw_of(pose(0, 0, yaw).orientation) == pytest.approx(yaw, abs=1e-12)


def test_yaw_of_general_quaternion():
    # 90 deg about x, then 30 deg about z: the yaw (z-y-x Euler) is 30 deg
    c, s = math.cos(math.radians(15)), math.sin(math.radians(15))
    qx = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))
    qz = (0.0, 0.0, s, c)
    # q = qz * qx (Hamilton product)
    x = qz[3] * qx[0] + qz[0] * qx[3] + qz[1] * qx[2] - qz[2] * qx[1]
    y = qz[3] * qx[1] - qz[0] * qx[2] + qz[1] * qx[3] + qz[2] * qx[0]
    z = qz[3] * qx[2] + qz[0] * qx[1] - qz[1] * qx[0] + qz[2] * qx[3]
    w = qz[3] * qx[3] - qz[0] * qx[0] - qz[1] * qx[1] - qz[2] * qx[2]
    assert d.yaw_of(N(x=x, y=y, z=z, w=w)) == pytest.approx(math.radians(30), abs=1e-12)


def test_arena_event_and_bad_arena():
    ev = d.to_event('/arena', arena())
    assert ev == {'kind': 'arena', 'size_m': 1.0, 'tiles': 5, 'vibrating': [1] + [0] * 24,
                  'fill': 0.04, 'seed': 4}
    with pytest.raises(ValueError, match='24 tiles'):
        d.to_event('/arena', arena(vib=[0] * 24))


def test_poses_event_ids_by_index_and_nan_as_none():
    ev = d.to_event('/sim/poses', poses(1.5, (0.1, 0.2, 0.3), (math.nan, math.nan, math.nan)))
    assert ev['t'] == 1.5
    assert ev['robots'][0] == {'id': 1, 'x': 0.1, 'y': 0.2, 'yaw': pytest.approx(0.3)}
    assert ev['robots'][1] == {'id': 2, 'x': None, 'y': None, 'yaw': None}
    json.loads(dumps(ev))   # no NaN in the JSON


def test_state_event_checks_id_and_belief():
    ev = d.to_event('/robot_3/state', state(3, 2.0, 0.25, 1, 1.75))
    assert (ev['id'], ev['t'], ev['belief'], ev['decision'], ev['decision_time']) == \
        (3, 2.0, 0.25, 1, 1.75)
    assert d.to_event('/robot_3/state', state(3, 2.0, 0.25))['decision_time'] is None
    with pytest.raises(ValueError, match='robot_id=2'):
        d.to_event('/robot_3/state', state(2, 2.0, 0.25))
    with pytest.raises(ValueError, match='belief=1.5'):
        d.to_event('/robot_3/state', state(3, 2.0, 1.5))
    with pytest.raises(ValueError, match='expected type'):
        d.to_event('/robot_3/state', N(robot_id=3))


def test_unwatched_topic_gives_no_event():
    assert d.to_event('/robot_1/cmd_vel', N()) is None


def test_belief_colour_is_linear_between_the_two_ends():
    assert d.belief_rgb(0.0) == (214, 39, 40)
    assert d.belief_rgb(1.0) == (31, 119, 180)
    # p = 0.5: halfway, rounded half up: (122.5, 79, 110) -> (123, 79, 110)
    assert d.belief_rgb(0.5) == (123, 79, 110)
    assert d.belief_rgb(0.2) == (177, 55, 68)    # 214 - 36.6, 39 + 16, 40 + 28
    assert d.belief_rgb(None) == (128, 128, 128)
    assert d.belief_rgb(7.0) == d.belief_rgb(1.0)


# the view -------------------------------------------------------------------------------------

def test_timeline_takes_changes_only():
    v = d.TrialView()
    for t, p, dec in ((1, 0.5, -1), (2, 0.505, -1), (3, 0.52, -1), (4, 0.52, 0), (5, 0.52, 0)):
        v.apply(d.to_event('/robot_1/state', state(1, t, p, dec)))
    assert v.timeline == [[1.0, 1, 0.5, -1], [3.0, 1, 0.52, -1], [4.0, 1, 0.52, 0]]


def test_frames_carry_only_what_changed():
    v = d.TrialView()
    v.apply(d.to_event('/arena', arena()))
    v.apply(d.to_event('/robot_1/state', state(1, 1, 0.5)))
    snap, cur = v.snapshot()
    assert snap['type'] == 'snapshot' and snap['arena']['tiles'] == 5
    assert len(snap['timeline']) == 1
    v.apply(d.to_event('/robot_1/state', state(1, 2, 0.9, 0, 2.0)))
    v.apply(d.to_event('/swarm/broadcast', opinion(2.0, 1, 1)))
    v.apply(d.to_event('/sim/poses', poses(2.0, (0.3, 0.4, 0.0))))
    fr, cur = v.frame(cur)
    assert fr['type'] == 'frame' and 'arena' not in fr
    assert fr['timeline'] == [[2.0, 1, 0.9, 0]]
    assert [b['seq'] for b in fr['broadcasts']] == [1]
    assert fr['decided'] == 1
    assert fr['robots'] == [{'id': 1, 'x': 0.3, 'y': 0.4, 'yaw': 0.0, 'belief': 0.9,
                             'decision': 0, 'decision_time': 2.0, 'state_t': 2.0,
                             'own_observations': 4, 'msgs_sent': 5, 'msgs_received': 6,
                             'rgb': list(d.belief_rgb(0.9))}]
    fr, cur = v.frame(cur)
    assert fr['timeline'] == [] and fr['broadcasts'] == []
    v.apply(d.to_event('/arena', arena(vib=[0] * 25)))
    fr, cur = v.frame(cur)
    assert fr['arena']['vibrating'] == [0] * 25
    v.reset()
    fr, _ = v.frame(cur)    # the page is ahead of a reset view: it gets a snapshot
    assert fr['type'] == 'snapshot' and fr['timeline'] == []


def test_broadcasts_beyond_the_kept_ones_give_a_snapshot():
    v = d.TrialView()
    _, cur = v.snapshot()
    for k in range(d.BROADCASTS_KEPT + 5):
        v.apply(d.to_event('/swarm/broadcast', opinion(k, 1, k + 1)))
    fr, _ = v.frame(cur)
    assert fr['type'] == 'snapshot' and len(fr['broadcasts']) == d.BROADCASTS_KEPT
    assert fr['n_broadcasts'] == d.BROADCASTS_KEPT + 5


def test_rtf_over_the_last_wall_seconds():
    v = d.TrialView()
    for k in range(11):                   # 10 sim s per wall s
        v.set_clock(10.0 * k * 0.5, 100.0 + 0.5 * k)
    assert v.rtf == pytest.approx(10.0)
    for k in range(1, 21):                # then 2 sim s per wall s for 10 wall s
        v.set_clock(50.0 + 2.0 * k * 0.5, 105.0 + 0.5 * k)
    assert v.rtf == pytest.approx(2.0)    # the window holds only the slower part
    for k in range(1, 5):                 # a stopped clock
        v.set_clock(70.0, 115.0 + k)
    assert v.rtf == pytest.approx(0.0)


# replay ---------------------------------------------------------------------------------------

def replay_events():
    evs = [(0.0, d.to_event('/arena', arena()))]
    for k in range(1, 21):                # robot 1 moves 1 cm per s; belief k / 20
        t = float(k)
        evs.append((t, d.to_event('/sim/poses', poses(t, (0.01 * k, 0.5, 0.0)))))
        evs.append((t, d.to_event('/robot_1/state', state(1, t, k / 20.0))))
    return evs


def test_replay_plays_pauses_speeds_and_seeks():
    r = d.Replay(replay_events(), speed=2.0)
    assert (r.t0, r.t1, r.t) == (0.0, 20.0, 0.0)
    r.advance(1.5)                        # 3 trial s
    assert r.t == 3.0 and r.view.robots()[0]['x'] == pytest.approx(0.03)
    assert r.view.sim_s == 3.0 and r.view.rtf == 2.0
    r.command({'cmd': 'pause'})
    r.advance(5.0)
    assert r.t == 3.0 and r.view.rtf == 0.0
    r.command({'cmd': 'seek', 'value': 12.5})
    assert r.view.robots()[0]['belief'] == pytest.approx(12 / 20)
    r.command({'cmd': 'seek', 'value': 4})     # backwards: rebuilt from the start
    assert r.view.robots()[0]['x'] == pytest.approx(0.04)
    assert r.view.timeline[-1] == [4.0, 1, 0.2, -1] and len(r.view.timeline) == 4
    r.command({'cmd': 'speed', 'value': 8})
    r.command({'cmd': 'play'})
    r.advance(100.0)                      # runs to the end and stops there
    assert r.t == 20.0 and not r.playing
    assert r.view.replay == {'t': 20.0, 't0': 0.0, 't1': 20.0, 'speed': 8.0,
                             'playing': False}
    r.command({'cmd': 'play'})            # play at the end starts over
    assert r.t == 0.0 and r.playing and r.view.timeline == []
    with pytest.raises(ValueError, match='speed=0.0 is out of range'):
        r.command({'cmd': 'speed', 'value': 0})
    with pytest.raises(ValueError, match="command 'jump'"):
        r.command({'cmd': 'jump'})


def test_events_from_messages_skips_malformed_and_unwatched():
    msgs = [('/robot_1/state', 1.0, state(1, 1.0, 0.5)),
            ('/robot_1/state', 2.0, state(2, 2.0, 0.5)),        # wrong id
            ('/robot_1/pose_gt', 2.0, N()),
            ('/arena', 0.5, arena())]
    evs, bad = d.events_from_messages(msgs)
    assert bad == 1 and [e['kind'] for _, e in evs] == ['state', 'arena']
    with pytest.raises(ValueError, match='none of the topics'):
        d.Replay([])


# markers --------------------------------------------------------------------------------------

def test_arena_markers_put_row_zero_at_the_largest_y():
    tiles, border = d.arena_markers(d.to_event('/arena', arena()))
    assert tiles['type'] == d.CUBE_LIST and len(tiles['points']) == 25
    # tile index 0 = (col 0, row 0): x in [0, 0.2], y in [0.8, 1.0]
    assert tiles['points'][0][:2] == pytest.approx((0.1, 0.9))
    assert tiles['points'][24][:2] == pytest.approx((0.9, 0.1))
    assert tiles['colors'][0] == d.TILE_ON_RGBA and tiles['colors'][1] == d.TILE_OFF_RGBA
    assert border['points'][2] == (1.0, 1.0, 0)


def test_robot_markers():
    v = d.TrialView()
    v.apply(d.to_event('/sim/poses', poses(1.0, (0.3, 0.4, 1.0), (math.nan, 0.0, 0.0))))
    v.apply(d.to_event('/robot_1/state', state(1, 1.0, 0.0, 1, 1.0)))
    ms = d.robot_markers(v.robots())
    assert ms[0]['action'] == d.DELETEALL
    assert [m['type'] for m in ms[1:]] == [d.CYLINDER, d.ARROW, d.TEXT_VIEW_FACING]
    assert ms[1]['pose'][:2] == (0.3, 0.4) and ms[2]['pose'][3] == pytest.approx(1.0)
    assert ms[1]['rgba'] == pytest.approx((214 / 255, 39 / 255, 40 / 255, 1.0))
    assert ms[3]['text'] == '1 V'


# server ---------------------------------------------------------------------------------------

@pytest.fixture
def server():
    v = d.TrialView()
    v.apply(d.to_event('/arena', arena()))
    srv = DashboardServer(v, port=0, period_s=0.05)
    srv.start()
    yield srv, v
    srv.stop()


def test_server_serves_page_files_and_state(server):
    srv, v = server
    page = urllib.request.urlopen(srv.url, timeout=10).read().decode()
    assert '/static/dashboard.js' in page and 'http' not in page.replace('http-equiv', '')
    js = urllib.request.urlopen(srv.url + 'static/dashboard.js', timeout=10).read().decode()
    assert 'dashboardProbe' in js
    state_doc = json.loads(urllib.request.urlopen(srv.url + 'state.json', timeout=10).read())
    assert state_doc['arena']['tiles'] == 5 and state_doc['mode'] == 'live'
    with pytest.raises(urllib.error.HTTPError, match='404'):
        urllib.request.urlopen(srv.url + 'static/../dashboard.py', timeout=10)


def test_server_websocket_snapshot_frames_and_refused_command(server):
    import aiohttp
    srv, v = server

    async def talk():
        async with aiohttp.ClientSession() as s:
            async with s.ws_connect(srv.url + 'ws') as ws:
                first = json.loads((await ws.receive(timeout=20)).data)
                v.apply(d.to_event('/robot_2/state', state(2, 3.0, 0.7)))
                for _ in range(100):
                    fr = json.loads((await ws.receive(timeout=20)).data)
                    if fr['timeline']:
                        break
                await ws.send_str(json.dumps({'cmd': 'pause'}))
                for _ in range(100):
                    err = json.loads((await ws.receive(timeout=20)).data)
                    if err['type'] == 'error':
                        break
                return first, fr, err

    first, fr, err = asyncio.run(talk())
    assert first['type'] == 'snapshot' and first['arena']['tiles'] == 5
    assert fr['type'] == 'frame' and fr['timeline'] == [[3.0, 2, 0.7, -1]]
    assert 'takes no commands' in err['error']


def test_server_port_in_use_is_reported():
    v = d.TrialView()
    a = DashboardServer(v, port=0)
    a.start()
    try:
        with pytest.raises(OSError, match=f'127.0.0.1:{a.port}'):
            DashboardServer(v, port=a.port).start()
    finally:
        a.stop()
    with pytest.raises(ValueError, match='port=70000'):
        DashboardServer(v, port=70000)
