# graspbag_msgs/msg/ObjectDescription
string label                      # "cylinder" | "cube" | "prism" | "mesh" | "" (unknown)
float64[] dimensions              # cylinder [radius, height]; cube [x, y, z] edges; prism [a, b, c, height]
geometry_msgs/Pose pose           # object frame in the hand frame
string mesh_uri                   # for "mesh" only
