"""The Python API of graspbag_runtime: every stubbed name called, the shapes of its answers
(those of `graspbag drive`), and its errors (ValueError for bad input, OSError for an unreadable
policy file, RuntimeError out of order; never a crash). CI also type-checks this file against
the stubs with `mypy --strict`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

import graspbag_runtime
from graspbag_runtime import Hand, Runtime

if TYPE_CHECKING:  # the dicts' shapes exist in the stubs only
    from graspbag_runtime import Contact, FingerName

REPO = Path(__file__).resolve().parents[3]
POLICY_FILE = REPO / 'fixtures/replay/policy.json'
WORLD_FILE = REPO / 'fixtures/worlds/meshes.json'


def contact(finger: FingerName, a: float) -> Contact:
    return {'finger': finger, 'in_contact': True,
            'position': [0.03 * math.cos(a), 0.03 * math.sin(a), 0.0],
            'normal': [math.cos(a), math.sin(a), 0.0], 'normal_force': 0.07}


PROBE = [contact('T', -1.4), contact('1', 1.2), contact('2', 2.0)]


def test_module_constants() -> None:
    assert graspbag_runtime.TRIAL_TOPIC == '/grasp/trial'
    assert graspbag_runtime.CONTROLLER_TOPIC == '/grasp/controller'
    assert graspbag_runtime.MAX_PROBES == 50
    assert graspbag_runtime.MAX_CONTACTS >= 3
    assert graspbag_runtime.__version__ == '0.1.0'
    assert sorted(graspbag_runtime.__all__) == sorted(
        ['CONTROLLER_TOPIC', 'Hand', 'MAX_CONTACTS', 'MAX_PROBES', 'Runtime', 'TRIAL_TOPIC',
         '__version__'])


def test_a_trial_of_always_t12_begins_steps_and_ends_with_ended() -> None:
    hand = Runtime('always:T12', seed=3)
    assert (hand.policy, hand.seed, hand.fallbacks, hand.trial_id) == ('always:T12', 3, 0, None)
    assert repr(hand) == 'Runtime("always:T12", seed=3)'
    assert hand.controller_settings['delta'] == 0.01
    begun = hand.begin(4, object={'label': 'cube', 'dimensions': [0.05, 0.05, 0.05]})
    assert begun == {
        'trial_id': 4, 'first_controller': 'T12',
        'events': [
            {'topic': '/grasp/trial', 'event': 'STARTED', 'probe_index': 0,
             'object': {'label': 'cube', 'dimensions': [0.05, 0.05, 0.05]}},
            {'topic': '/grasp/controller', 'event': 'ACTIVATED', 'probe_index': 0,
             'contact_set': 'T12'},
        ]}
    assert hand.trial_id == 4
    first = hand.step(PROBE)
    assert first['probe_index'] == 0 and first['trial_id'] == 4
    assert first['epsilon'] is not None and first['epsilon'] > 0
    assert first['epsilon_dot'] is None  # a segment's first probe
    assert (first['converged'], first['action'], first['events']) == (False, 'keep', [])
    assert sorted(first['commands']) == ['1', '2', 'T']
    assert all(len(d) == 3 and isinstance(d, list) for d in first['commands'].values())
    # The same contacts again: ε̇ = 0, converged, and always:T12 terminates.
    second = hand.step(PROBE)
    assert second['epsilon_dot'] == 0.0 and second['converged']
    assert second['action'] == 'terminate' and second['commands'] == {}
    assert [e['event'] for e in second['events']] == ['CONVERGED', 'ENDED']
    ended = second['events'][1]
    assert ended['end_reason'] == 'terminated' and ended['probe_index'] == 1
    assert ended['topic'] == '/grasp/trial'
    assert 'switch_to' not in second
    mu0, score = ended['mu0'], ended['score']
    assert mu0 is not None and score == max(0.0, 1.0 - mu0)
    assert hand.trial_id is None
    with pytest.raises(RuntimeError, match='trial 4 ended at probe 1'):
        hand.step(PROBE)
    # The next trial begins.
    assert hand.begin(5, seed=9, first_controller='12')['first_controller'] == '12'
    assert hand.step(PROBE)['contact_set'] == '12'


def test_the_probe_limit_ends_a_trial_that_never_converges() -> None:
    hand = Runtime('always:T1')
    hand.begin(0)
    antipodal = [contact('T', -1.4), contact('1', -1.4 + math.pi), contact('2', 2.0)]
    for k in range(graspbag_runtime.MAX_PROBES):
        # ε alternates between 0 (an antipodal pair) and that of PROBE: |ε̇| > δ at every probe
        reply = hand.step(antipodal if k % 2 else PROBE)
        assert not reply['converged'], reply
        if k < graspbag_runtime.MAX_PROBES - 1:
            assert reply['action'] in ('keep', 'switch'), reply
        else:
            assert reply['action'] is None
            ended = [e for e in reply['events'] if e['event'] == 'ENDED']
            assert len(ended) == 1 and ended[0]['probe_index'] == 49, reply
            assert ended[0]['end_reason'] == 'probe_limit'


def test_a_missing_finger_gives_an_undefined_epsilon_not_an_error() -> None:
    hand = Runtime('always:T12')
    hand.begin(0)
    reply = hand.step([contact('T', -1.4)])
    assert reply['epsilon'] is None and reply['commands'] == {}


def test_a_policy_file_runs_with_its_controller_settings() -> None:
    hand = Runtime(str(POLICY_FILE), seed=11)
    assert hand.controller_settings['delta'] == 0.01
    assert hand.begin(0)['first_controller'] in ('T1', 'T2', '12', 'T12')
    assert hand.step(PROBE)['fallbacks'] == hand.fallbacks


def test_bad_policies_are_value_or_os_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match='builtin:nope: no such built-in policy'):
        Runtime('builtin:nope')
    with pytest.raises(OSError, match='/nonexistent/policy.json'):
        Runtime('/nonexistent/policy.json')
    bad = tmp_path / 'policy.json'
    bad.write_text('{"format": 1}')
    with pytest.raises(ValueError, match='policy.json'):
        Runtime(str(bad))
    with pytest.raises(ValueError, match='not an integer in 0..=18446744073709551615'):
        Runtime('native', seed=-1)
    with pytest.raises(TypeError):
        Runtime('native', seed='1')  # type: ignore[arg-type]


def test_bad_input_is_a_value_error_and_the_trial_goes_on() -> None:
    hand = Runtime('native')
    with pytest.raises(RuntimeError, match='no trial has begun'):
        hand.step(PROBE)
    with pytest.raises(ValueError, match='not an integer in 0..=4294967295'):
        hand.begin(-1)
    with pytest.raises(ValueError, match='not an integer'):
        hand.begin(2**32)
    with pytest.raises(ValueError, match='first_controller: unknown variant `T3`'):
        hand.begin(0, first_controller='T3')  # type: ignore[arg-type]
    hand.begin(0)
    for bad, message in [
        ([{'finger': 'X'}], r'contacts\[0\].finger: unknown variant `X`'),
        ([dict(PROBE[0], normal=[1.0, 0.0])], r'contacts\[0\].normal: expected sequence of length 3, got 2'),
        ([dict(PROBE[0], extra=1)], r'contacts\[0\].extra: unknown field `extra`'),
        ([PROBE[0]] * 17, 'contacts: 17 contacts, more than 16'),
        (5, 'contacts: expected a list'),
    ]:
        with pytest.raises(ValueError, match=message):
            hand.step(bad)  # type: ignore[arg-type]
    assert hand.step(PROBE)['probe_index'] == 0, 'a refused probe is no probe'


def test_a_hand_turns_the_commands_into_joint_targets(tmp_path: Path) -> None:
    hand = Hand(str(WORLD_FILE))
    names = hand.joint_names
    assert sorted(names) == ['1', '2', 'T']
    assert names['T'] == ['t_abduction', 't_proximal', 't_distal']
    assert repr(hand) == f'Hand("{WORLD_FILE}")'
    runtime = Runtime('always:T12', seed=3)
    runtime.begin(0)
    hand.begin()
    # Contacts on a cylinder of 30 mm about the grasp centre, in each finger's reach.
    probe = [contact('T', -1.57), contact('1', 0.7), contact('2', 2.4)]
    reply = runtime.step(probe)
    targets = hand.joint_targets(probe, reply['commands'])
    assert sorted(targets) == sorted(reply['commands'])
    for target in targets.values():
        assert len(target['joints']) == 3
        assert isinstance(target['clamped'], bool)
        assert target['clamped'] or target['error'] < 1e-5
    # Far out of reach: clamped, within the limits.
    far = hand.joint_targets(probe, {'T': [0.0, 0.0, -1.0]})
    assert far['T']['clamped'] and far['T']['error'] > 0.5
    hand.report({'T': [0.0, 0.1, 0.2], '1': [0.0, 0.1, 0.2], '2': [0.0, 0.1, 0.2]})
    with pytest.raises(ValueError, match='reports 2 joints'):
        hand.report({'T': [0.0, 0.1], '1': [0.0, 0.1, 0.2], '2': [0.0, 0.1, 0.2]})
    with pytest.raises(ValueError, match='every finger'):
        hand.report({'T': [0.0, 0.1, 0.2]})
    with pytest.raises(ValueError, match='not a finger'):
        hand.joint_targets(probe, {'4': [0.0, 0.0, 0.0]})  # type: ignore[dict-item]
    with pytest.raises(OSError):
        Hand(str(tmp_path / 'none.json'))
    planar = tmp_path / 'planar.json'
    planar.write_text('{"spatial": {"reach": "arcs"}}')
    with pytest.raises(ValueError, match='no hand of kinematic chains'):
        Hand(str(planar))
