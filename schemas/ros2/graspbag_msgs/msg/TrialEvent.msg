# graspbag_msgs/msg/TrialEvent                                                       topic /grasp/trial
uint8 STARTED=0
uint8 ENDED=1
std_msgs/Header header
uint32 trial_id
uint8 event
graspbag_msgs/ObjectDescription object   # at STARTED; label "" when the object is unknown
float64 mu0                       # at ENDED: μ0 of the final grasp (§3); NaN when not computed; +inf when infinite
float64 score                     # at ENDED: max(0, 1 - μ0); NaN when not computed
string end_reason                 # at ENDED: "terminated" | "probe_limit" | "aborted" (the trial was given up: no grasp)
