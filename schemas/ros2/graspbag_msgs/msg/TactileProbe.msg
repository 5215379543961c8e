# graspbag_msgs/msg/TactileProbe — one probe: the supervisor's settled measurement   topic /tactile/probe
std_msgs/Header header
uint32 trial_id
uint32 probe_index                # 0-based within the trial
graspbag_msgs/Contact[] contacts  # one entry per finger of the hand
