# graspbag_msgs/msg/Contact — one fingertip's tactile estimate, hand frame
uint8 FINGER_T=0
uint8 FINGER_1=1
uint8 FINGER_2=2
uint8 finger
bool in_contact
geometry_msgs/Point position      # metres; the fingertip's position, in contact or not
geometry_msgs/Vector3 normal      # unit OUTWARD surface normal at the contact; zeros when not in contact
float64 normal_force              # newtons (the supervisor keeps it in [0.05, 0.1] while probing)
