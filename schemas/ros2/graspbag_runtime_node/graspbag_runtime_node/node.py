"""The rclpy glue of the reference node (README.md): messages in, `HandLoop` (loop.py), messages
out. Importable only where rclpy and graspbag_msgs are; untested in graspbag's CI, which has no
ROS 2 (the logic it calls is: test/test_loop.py).

    ros2 run graspbag_runtime_node runtime_node --ros-args -p policy:=/path/to/policy.json -p seed:=0 \
        -p hand_description:=/path/to/world.json   # optional: joint targets
"""

from __future__ import annotations

from typing import Any

import graspbag_runtime
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3, Vector3Stamped
from graspbag_msgs.msg import Contact, ControllerEvent, ObjectDescription, TactileProbe, TrialEvent
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .loop import (COMMAND, CONTROLLER, FINGER_IDS, FINGER_NAMES, JOINTS, PROBE, TRIAL, HandLoop,
                   Out)

QOS_DEPTH = 100


def _time(stamp_ns: int) -> Time:
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def contacts_of(msg: TactileProbe) -> list[dict[str, Any]]:
    """The estimator's TactileProbe as the runtime's contacts."""
    return [{'finger': FINGER_NAMES[c.finger], 'in_contact': bool(c.in_contact),
             'position': [c.position.x, c.position.y, c.position.z],
             'normal': [c.normal.x, c.normal.y, c.normal.z],
             'normal_force': c.normal_force} for c in msg.contacts]


def object_of(msg: ObjectDescription) -> dict[str, Any]:
    p = msg.pose
    return {'label': msg.label, 'dimensions': list(msg.dimensions), 'mesh_uri': msg.mesh_uri,
            'pose': {'position': [p.position.x, p.position.y, p.position.z],
                     'orientation': [p.orientation.x, p.orientation.y, p.orientation.z,
                                     p.orientation.w]}}


def _object_msg(obj: dict[str, Any]) -> ObjectDescription:
    pose = obj.get('pose') or {'position': [0.0, 0.0, 0.0], 'orientation': [0.0, 0.0, 0.0, 1.0]}
    (x, y, z), (qx, qy, qz, qw) = pose['position'], pose['orientation']
    return ObjectDescription(label=obj['label'], dimensions=list(obj['dimensions']),
                             pose=Pose(position=Point(x=x, y=y, z=z),
                                       orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
                             mesh_uri=obj['mesh_uri'])


class RuntimeNode(Node):
    """Parameters: policy (a built-in name or a policy.json path), seed (the session seed),
    frame_id (of the commands, default "hand"), hand_description (a world document or hand
    description of kinematic chains; default "": no joint targets). Subscribes /hand/contacts
    (TactileProbe from the contact estimator) and ~/request (TrialEvent from the supervisor:
    STARTED begins trial_id with its object, ENDED aborts); publishes /tactile/probe,
    /grasp/controller, /grasp/trial, /hand/command/finger_<T|1|2> and, with a hand description,
    /hand/joint_targets (sensor_msgs/JointState; a target out of reach is logged)."""

    def __init__(self) -> None:
        super().__init__('graspbag_runtime')
        policy = self.declare_parameter('policy', 'native').value
        seed = self.declare_parameter('seed', 0).value
        self.frame_id = self.declare_parameter('frame_id', 'hand').value
        description = self.declare_parameter('hand_description', '').value
        hand = graspbag_runtime.Hand(description) if description else None
        self.loop = HandLoop(graspbag_runtime.Runtime(policy, seed=seed), hand)
        self.joint_targets = self.create_publisher(JointState, '/hand/joint_targets', QOS_DEPTH)
        self.publishers_by_kind = {
            PROBE: self.create_publisher(TactileProbe, '/tactile/probe', QOS_DEPTH),
            CONTROLLER: self.create_publisher(ControllerEvent, graspbag_runtime.CONTROLLER_TOPIC,
                                              QOS_DEPTH),
            TRIAL: self.create_publisher(TrialEvent, graspbag_runtime.TRIAL_TOPIC, QOS_DEPTH),
        }
        self.command_publishers = {
            finger: self.create_publisher(Vector3Stamped, f'/hand/command/finger_{finger}',
                                          QOS_DEPTH)
            for finger in FINGER_IDS}
        self.create_subscription(TactileProbe, '/hand/contacts', self.on_contacts, QOS_DEPTH)
        self.create_subscription(TrialEvent, '~/request', self.on_request, QOS_DEPTH)
        self.get_logger().info(f'policy {policy}, session seed {seed}')

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def on_request(self, msg: TrialEvent) -> None:
        if msg.event == TrialEvent.STARTED:
            self.publish(self.loop.begin(msg.trial_id, object_of(msg.object), self.now_ns()))
        else:
            self.publish(self.loop.abort(self.now_ns()))

    def on_contacts(self, msg: TactileProbe) -> None:
        try:
            outs = self.loop.probe(contacts_of(msg), self.now_ns())
        except (ValueError, KeyError) as err:
            self.get_logger().error(f'probe refused: {err}')
            return
        if not outs:
            self.get_logger().warn('a probe while no trial runs: dropped')
        self.publish(outs)

    def publish(self, outs: list[Out]) -> None:
        for out in outs:
            f = out.fields
            header = {'stamp': _time(f['stamp_ns']), 'frame_id': self.frame_id}
            if out.kind == JOINTS:
                joints = JointState(name=f['name'], position=f['position'])
                joints.header.stamp, joints.header.frame_id = header['stamp'], header['frame_id']
                self.joint_targets.publish(joints)
                if f['clamped']:
                    self.get_logger().warn(f"joint targets out of reach: {f['clamped']}")
                continue
            if out.kind == COMMAND:
                dx, dy, dz = f['displacement']
                msg: Any = Vector3Stamped(vector=Vector3(x=dx, y=dy, z=dz))
                msg.header.stamp, msg.header.frame_id = header['stamp'], header['frame_id']
                self.command_publishers[f['finger']].publish(msg)
                continue
            if out.kind == PROBE:
                msg = TactileProbe(trial_id=f['trial_id'], probe_index=f['probe_index'], contacts=[
                    Contact(finger=FINGER_IDS[c['finger']], in_contact=c['in_contact'],
                            position=Point(x=c['position'][0], y=c['position'][1],
                                           z=c['position'][2]),
                            normal=Vector3(x=c['normal'][0], y=c['normal'][1],
                                           z=c['normal'][2]),
                            normal_force=float(c.get('normal_force', 0.0)))
                    for c in f['contacts']])
            elif out.kind == CONTROLLER:
                msg = ControllerEvent(trial_id=f['trial_id'], probe_index=f['probe_index'],
                                      event=f['event'], contact_set=f['contact_set'])
            else:
                msg = TrialEvent(trial_id=f['trial_id'], event=f['event'],
                                 object=_object_msg(f['object']), mu0=f['mu0'],
                                 score=f['score'], end_reason=f['end_reason'])
            msg.header.stamp, msg.header.frame_id = header['stamp'], header['frame_id']
            self.publishers_by_kind[out.kind].publish(msg)


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = RuntimeNode()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
