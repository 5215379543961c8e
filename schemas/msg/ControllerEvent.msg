# graspbag_msgs/msg/ControllerEvent                                                  topic /grasp/controller
uint8 ACTIVATED=0
uint8 CONVERGED=1
std_msgs/Header header
uint32 trial_id
uint32 probe_index                # ACTIVATED: the first probe under the controller; CONVERGED: the probe at which it converged
uint8 event
string contact_set                # "T1", "T2", "12" or "T12": fingers enlisted, in the order T,1,2
