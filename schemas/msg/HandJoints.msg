# graspbag_msgs/msg/HandJoints — a hand of kinematic chains as a probe measured it   topic /hand/joints
std_msgs/Header header            # stamped 1 µs before the probe it goes with
uint32 trial_id
uint32 probe_index                # the probe measured with the hand in this configuration
string[] name                     # the joints, finger T then 1 then 2, each palm first (as sensor_msgs/JointState)
float64[] position                # radians, as name
bool[] clamped                    # per finger T, 1, 2: its last move (or its placement) stopped short, out of its reach
