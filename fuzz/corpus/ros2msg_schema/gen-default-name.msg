# graspbag_msgs/msg/TactileProbe — one probe: the supervisor's settled measurement   topic /tactile/probe
std_msgs/Header header
uint32 trial_id
uint32 probe_index                # 0-based within the trial
graspbag_msgs/Contact[] contacts  # one entry per finger of the hand

================================================================================
MSG: graspbag_msgs/Contact
# graspbag_msgs/msg/Contact — one fingertip's tactile estimate, hand frame
uint8 FINGER_T=0
uint8 FINGER_1=1
uint8 FINGER_2=2
uint8 finger
bool in_contact
geometry_msgs/Point position      # metres; the fingertip's position, in contact or not
geometry_msgs/Vector3 normal      # unit OUTWARD surface normal at the contact; zeros when not in contact
float64 normal_force              # newtons (the supervisor keeps it in [0.05, 0.1] while probing)

================================================================================
MSG: geometry_msgs/Point
# This contains the position of a point in free space
float64 x
float64 y
float64 z

================================================================================
MSG: geometry_msgs/Vector3
# This represents a vector in free space.

# This is semantically different than a point.
# A vector is always anchored at the origin.
# When a transform is applied to a vector, only the rotational component is applied.

float64 x
float64 y
float64 z

================================================================================
MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id

================================================================================
MSG: builtin_interfaces/Time
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component. 
# e.g.
# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}
# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}
uint32 nanosec
