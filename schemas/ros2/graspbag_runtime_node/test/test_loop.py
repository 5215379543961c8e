"""The reference node's logic (graspbag_runtime_node/loop.py), without rclpy: what it publishes
for the supervisor's requests and the estimator's probes, and that those messages, recorded,
are a recording `graspbag ingest --strict` reads with the same trials — driven by the replay
fixture's probes, whose logged events the node reproduces.

Needs the graspbag_runtime wheel and rosbags (as in .ci/interop) and the release binary
(`$GRASPBAG_BIN`, else `$CARGO_TARGET_DIR/release/graspbag`, else target/release/graspbag).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import graspbag_runtime

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[3]
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(REPO / 'bindings/python/tests'))
from graspbag_runtime_node.loop import (  # noqa: E402
    COMMAND, CONTROLLER, JOINTS, PROBE, TRIAL, HandLoop, Out, mu0_and_score)
from recorded import read_trials  # noqa: E402

FIXTURE = REPO / 'fixtures/replay/recordings/explore-s11-0000'
TOPICS = {PROBE: ('/tactile/probe', 'graspbag_msgs/msg/TactileProbe'),
          CONTROLLER: ('/grasp/controller', 'graspbag_msgs/msg/ControllerEvent'),
          TRIAL: ('/grasp/trial', 'graspbag_msgs/msg/TrialEvent')}


def contact(finger: str, a: float) -> dict[str, Any]:
    return {'finger': finger, 'in_contact': True,
            'position': [0.03 * math.cos(a), 0.03 * math.sin(a), 0.0],
            'normal': [math.cos(a), math.sin(a), 0.0], 'normal_force': 0.07}


PROBE_CONTACTS = [contact('T', -1.4), contact('1', 1.2), contact('2', 2.0)]


def kinds(outs: list[Out]) -> list[tuple[str, Any]]:
    return [(o.kind, o.fields.get('event', o.fields.get('finger'))) for o in outs]


def test_a_trial_from_begin_to_ended() -> None:
    loop = HandLoop(graspbag_runtime.Runtime('always:T12'))
    assert loop.probe(PROBE_CONTACTS, 1) == [] and loop.dropped == 1
    begun = loop.begin(7, {'label': 'cube', 'dimensions': [0.05, 0.05, 0.05]}, 10)
    assert kinds(begun) == [(TRIAL, 0), (CONTROLLER, 0)]
    started, activated = begun
    assert started.fields['object']['label'] == 'cube' and started.fields['trial_id'] == 7
    assert activated.fields == {'stamp_ns': 10, 'trial_id': 7, 'probe_index': 0, 'event': 0,
                                'contact_set': 'T12'}
    first = loop.probe(PROBE_CONTACTS, 20)
    assert kinds(first) == [(PROBE, None), (COMMAND, 'T'), (COMMAND, '1'), (COMMAND, '2')]
    assert first[0].fields['probe_index'] == 0 and first[0].fields['trial_id'] == 7
    assert first[0].fields['contacts'] == PROBE_CONTACTS
    assert all(len(o.fields['displacement']) == 3 for o in first[1:])
    second = loop.probe(PROBE_CONTACTS, 30)  # ε̇ = 0: converged, and always:T12 terminates
    assert kinds(second) == [(PROBE, None), (CONTROLLER, 1), (TRIAL, 1)]
    ended = second[-1].fields
    assert ended['end_reason'] == 'terminated' and ended['trial_id'] == 7
    assert 0.0 <= ended['mu0'] < math.inf and ended['score'] == max(0.0, 1.0 - ended['mu0'])
    assert loop.trial_id is None and loop.probe(PROBE_CONTACTS, 40) == []


def test_a_new_begin_or_an_abort_ends_the_running_trial_aborted() -> None:
    loop = HandLoop(graspbag_runtime.Runtime('native'))
    loop.begin(1, None, 0)
    loop.probe(PROBE_CONTACTS, 1)
    outs = loop.begin(2, None, 2)
    assert kinds(outs) == [(TRIAL, 1), (TRIAL, 0), (CONTROLLER, 0)]
    assert outs[0].fields['trial_id'] == 1 and outs[0].fields['end_reason'] == 'aborted'
    assert math.isnan(outs[0].fields['mu0']) and outs[1].fields['object']['label'] == ''
    assert kinds(loop.abort(3)) == [(TRIAL, 1)] and loop.abort(4) == []


def test_with_a_hand_the_commands_come_with_joint_targets() -> None:
    hand = graspbag_runtime.Hand(str(REPO / 'fixtures/worlds/meshes.json'))
    loop = HandLoop(graspbag_runtime.Runtime('always:T12', seed=1), hand)
    loop.begin(0, None, 1)
    # Contacts on a cylinder of 30 mm about the grasp centre, in each finger's reach.
    probe = [contact('T', -1.57), contact('1', 0.7), contact('2', 2.4)]
    outs = loop.probe(probe, 2)
    commands = [o for o in outs if o.kind == COMMAND]
    joints = [o for o in outs if o.kind == JOINTS]
    assert len(commands) == 3 and len(joints) == 1
    assert outs[-1].kind == JOINTS
    assert joints[0].fields['name'][:3] == ['t_abduction', 't_proximal', 't_distal']
    assert len(joints[0].fields['position']) == 9
    assert loop.clamped == len(joints[0].fields['clamped'])
    # Without a hand, no joint targets.
    plain = HandLoop(graspbag_runtime.Runtime('always:T12', seed=1))
    plain.begin(0, None, 1)
    assert all(o.kind != JOINTS for o in plain.probe(probe, 2))


def test_refused_contacts_raise_and_the_trial_goes_on() -> None:
    loop = HandLoop(graspbag_runtime.Runtime('native'))
    loop.begin(1, None, 0)
    with pytest.raises(ValueError, match='finger'):
        loop.probe([{'finger': 'X'}], 1)
    assert loop.probe(PROBE_CONTACTS, 2)[0].fields['probe_index'] == 0


def test_mu0_and_score_as_trial_event_fields() -> None:
    assert mu0_and_score({'mu0': 0.25, 'score': 0.75}) == (0.25, 0.75)
    assert mu0_and_score({'mu0': None, 'score': 0.0}) == (math.inf, 0.0)
    assert all(math.isnan(x) for x in mu0_and_score({'mu0': None, 'score': None}))


def graspbag_binary() -> Path:
    if os.environ.get('GRASPBAG_BIN'):
        return Path(os.environ['GRASPBAG_BIN'])
    target = Path(os.environ.get('CARGO_TARGET_DIR', REPO / 'target'))
    return (target if target.is_absolute() else REPO / target) / 'release' / 'graspbag'


def write_bag(bag: Path, outs: list[Out]) -> None:
    """What `ros2 bag record /tactile/probe /grasp/controller /grasp/trial` would write of
    `outs`, in publication order: rosbags' rosbag2 MCAP writer, graspbag_msgs from schemas/msg."""
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    for msg in sorted((REPO / 'schemas/msg').glob('*.msg')):
        ts.register(get_types_from_msg(msg.read_text(encoding='utf-8'),
                                       f'graspbag_msgs/msg/{msg.stem}'))
    T = ts.types

    def header(ns: int) -> Any:
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id='hand')

    def message(out: Out) -> Any:
        f = out.fields
        if out.kind == PROBE:
            contacts = [T['graspbag_msgs/msg/Contact'](
                finger={'T': 0, '1': 1, '2': 2}[c['finger']], in_contact=c['in_contact'],
                position=T['geometry_msgs/msg/Point'](*c['position']),
                normal=T['geometry_msgs/msg/Vector3'](*c['normal']),
                normal_force=c['normal_force']) for c in f['contacts']]
            return T['graspbag_msgs/msg/TactileProbe'](
                header=header(f['stamp_ns']), trial_id=f['trial_id'],
                probe_index=f['probe_index'], contacts=contacts)
        if out.kind == CONTROLLER:
            return T['graspbag_msgs/msg/ControllerEvent'](
                header=header(f['stamp_ns']), trial_id=f['trial_id'],
                probe_index=f['probe_index'], event=f['event'], contact_set=f['contact_set'])
        obj = f['object']
        desc = T['graspbag_msgs/msg/ObjectDescription'](
            label=obj['label'], dimensions=np.array(obj['dimensions'], dtype=np.float64),
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](0.0, 0.0, 0.0),
                orientation=T['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0)),
            mesh_uri=obj['mesh_uri'])
        return T['graspbag_msgs/msg/TrialEvent'](
            header=header(f['stamp_ns']), trial_id=f['trial_id'], event=f['event'],
            object=desc, mu0=f['mu0'], score=f['score'], end_reason=f['end_reason'])

    with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {kind: writer.add_connection(topic, typ, typestore=ts)
                 for kind, (topic, typ) in TOPICS.items()}
        for i, out in enumerate(outs):
            if out.kind in conns:
                # publication order: the log times of a recorder that received them in turn
                writer.write(conns[out.kind], out.fields['stamp_ns'] + i,
                             ts.serialize_cdr(message(out), TOPICS[out.kind][1]))


def test_what_the_node_publishes_is_a_recording_ingest_reads(tmp_path: Path) -> None:
    trials = read_trials(FIXTURE)[:12]
    loop = HandLoop(graspbag_runtime.Runtime('explore', seed=11))
    outs: list[Out] = []
    for n, trial in enumerate(trials):
        outs += loop.begin(trial.trial_id, {'label': trial.trial_events[0]['label']}, n * 10**9)
        for k, contacts in enumerate(trial.probes):
            outs += loop.probe(contacts, n * 10**9 + (k + 1) * 10**7)
        assert loop.trial_id is None, f'trial {trial.trial_id} did not end where it was logged'
    bag = tmp_path / 'node-session'
    write_bag(bag, outs)
    # The node reproduces the fixture's events: its recording reads back as the fixture does.
    for mine, logged in zip(read_trials(bag), trials, strict=True):
        assert mine.controller_events == logged.controller_events, mine.trial_id
        assert mine.probes == logged.probes and mine.probe_indices == logged.probe_indices
        assert [e['end_reason'] for e in mine.trial_events] == \
            [e['end_reason'] for e in logged.trial_events]
    binary = graspbag_binary()
    assert binary.is_file(), f'{binary}: no release binary (cargo build --release)'
    run = subprocess.run([str(binary), 'ingest', '--strict', str(bag), '--out',
                          str(tmp_path / 'dataset')], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    probes = sum(len(t.probes) for t in trials)
    assert f'probes {probes} (+{probes})' in run.stdout, run.stdout
    assert f'trials {len(trials)} (+{len(trials)})' in run.stdout, run.stdout
