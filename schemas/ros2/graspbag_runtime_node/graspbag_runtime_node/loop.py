"""The reference node's logic, in plain values (no rclpy): `HandLoop` runs graspbag_runtime's
trial loop between the supervisor, the hand's contact estimator and the fingers, and says what to
publish so that a `ros2 bag record` of /tactile/probe, /grasp/controller and /grasp/trial is a
recording `graspbag ingest` reads (docs/design.md §2a).

Each call returns the messages to publish, in order, as `Out(kind, fields)`: `fields` are the
message's fields by name (contacts and the object as dicts, the stamp in nanoseconds), `kind`
one of PROBE (graspbag_msgs/TactileProbe on /tactile/probe), CONTROLLER (ControllerEvent on
/grasp/controller), TRIAL (TrialEvent on /grasp/trial) and COMMAND (one enlisted finger's
fingertip displacement for the next probe, metres, hand frame: geometry_msgs/Vector3Stamped on
/hand/command/finger_<T|1|2>) and, with a hand of kinematic chains (graspbag_runtime.Hand),
JOINTS (the commanded fingers' joint targets: sensor_msgs/JointState on /hand/joint_targets).
node.py turns them into messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Mapping, Sequence
from typing import Any

PROBE = 'probe'
CONTROLLER = 'controller'
TRIAL = 'trial'
COMMAND = 'command'
JOINTS = 'joints'

# graspbag_msgs constants (schemas/msg/*.msg)
FINGER_NAMES = {0: 'T', 1: '1', 2: '2'}
FINGER_IDS = {name: i for i, name in FINGER_NAMES.items()}
CONTROLLER_EVENTS = {'ACTIVATED': 0, 'CONVERGED': 1}
TRIAL_EVENTS = {'STARTED': 0, 'ENDED': 1}

UNKNOWN_OBJECT = {'label': '', 'dimensions': [], 'pose': None, 'mesh_uri': ''}


@dataclass(frozen=True)
class Out:
    """A message to publish: its kind (module docs) and its fields by name."""

    kind: str
    fields: dict[str, Any]


def mu0_and_score(ended: Mapping[str, Any]) -> tuple[float, float]:
    """TrialEvent's mu0 and score of the runtime's ENDED (§2): NaN and NaN when not computed
    (score None), +inf and 0 when μ0 is infinite (mu0 None, score 0)."""
    score = ended.get('score')
    if score is None:
        return math.nan, math.nan
    mu0 = ended.get('mu0')
    return (math.inf if mu0 is None else float(mu0)), float(score)


class HandLoop:
    """One hand's trials under a graspbag_runtime.Runtime (module docs).

    The supervisor calls `begin` (the object it placed, label "" when unknown) and, to give a
    trial up, `abort`; the contact estimator's settled probes go to `probe`. A probe while no
    trial runs is dropped (counted in `dropped`): the estimator may publish between trials.
    """

    def __init__(self, runtime: Any, hand: Any = None) -> None:
        self.runtime = runtime
        self.hand = hand
        self.trial_id: int | None = None
        self.dropped = 0
        # Joint targets out of a finger's reach (published at the nearest it reaches).
        self.clamped = 0

    def begin(self, trial_id: int, obj: Mapping[str, Any] | None, stamp_ns: int) -> list[Out]:
        """Begins trial `trial_id` (abandoning one still running, which gets ENDED "aborted"):
        STARTED with the object, then ACTIVATED of the first controller at probe 0."""
        outs = self.abort(stamp_ns)
        described = dict(UNKNOWN_OBJECT, **(obj or {}))
        begun = self.runtime.begin(trial_id, object=described)
        if self.hand is not None:
            self.hand.begin()
        self.trial_id = trial_id
        for event in begun['events']:
            outs.append(self._event(event, stamp_ns, described))
        return outs

    def probe(self, contacts: Sequence[Mapping[str, Any]], stamp_ns: int) -> list[Out]:
        """A settled probe of every finger: republished as the running trial's next
        TactileProbe, then its events (CONVERGED, ACTIVATED after a switch, ENDED) and the
        commands for the next probe. Raises ValueError for contacts the runtime refuses (the
        trial goes on: the estimator may send the probe again)."""
        if self.trial_id is None:
            self.dropped += 1
            return []
        reply = self.runtime.step(list(contacts))
        outs = [Out(PROBE, {'stamp_ns': stamp_ns, 'trial_id': self.trial_id,
                            'probe_index': reply['probe_index'],
                            'contacts': [dict(c) for c in contacts]})]
        for event in reply['events']:
            outs.append(self._event(event, stamp_ns, None))
            if event['event'] == 'ENDED':
                self.trial_id = None
        for finger, displacement in sorted(reply['commands'].items(),
                                           key=lambda fc: FINGER_IDS[fc[0]]):
            outs.append(Out(COMMAND, {'stamp_ns': stamp_ns, 'finger': finger,
                                      'displacement': list(displacement)}))
        if self.hand is not None and reply['commands']:
            outs.append(self._joint_targets(contacts, reply['commands'], stamp_ns))
        return outs

    def _joint_targets(self, contacts: Sequence[Mapping[str, Any]],
                       commands: Mapping[str, Any], stamp_ns: int) -> Out:
        """The commanded fingers' joint targets, fingers in T, 1, 2 order, each palm first;
        `clamped` names the fingers whose target is out of reach (counted in `clamped`)."""
        targets = self.hand.joint_targets(list(contacts), dict(commands))
        names, positions, clamped = [], [], []
        for finger in sorted(targets, key=lambda f: FINGER_IDS[f]):
            names.extend(self.hand.joint_names[finger])
            positions.extend(targets[finger]['joints'])
            if targets[finger]['clamped']:
                clamped.append(finger)
        self.clamped += len(clamped)
        return Out(JOINTS, {'stamp_ns': stamp_ns, 'name': names, 'position': positions,
                            'clamped': clamped})

    def abort(self, stamp_ns: int) -> list[Out]:
        """Gives the running trial up (the supervisor lost the object, an operator stopped it):
        ENDED "aborted", no μ0; nothing when no trial runs."""
        if self.trial_id is None:
            return []
        trial_id, self.trial_id = self.trial_id, None
        return [Out(TRIAL, {'stamp_ns': stamp_ns, 'trial_id': trial_id,
                            'event': TRIAL_EVENTS['ENDED'], 'object': dict(UNKNOWN_OBJECT),
                            'mu0': math.nan, 'score': math.nan, 'end_reason': 'aborted'})]

    def _event(self, event: Mapping[str, Any], stamp_ns: int,
               obj: Mapping[str, Any] | None) -> Out:
        name = event['event']
        if name in CONTROLLER_EVENTS:
            return Out(CONTROLLER, {'stamp_ns': stamp_ns, 'trial_id': self.trial_id,
                                    'probe_index': event['probe_index'],
                                    'event': CONTROLLER_EVENTS[name],
                                    'contact_set': event['contact_set']})
        fields: dict[str, Any] = {'stamp_ns': stamp_ns, 'trial_id': self.trial_id,
                                  'event': TRIAL_EVENTS[name],
                                  'object': dict(obj or UNKNOWN_OBJECT),
                                  'mu0': math.nan, 'score': math.nan, 'end_reason': ''}
        if name == 'ENDED':
            fields['mu0'], fields['score'] = mu0_and_score(event)
            fields['end_reason'] = event['end_reason']
        return Out(TRIAL, fields)
