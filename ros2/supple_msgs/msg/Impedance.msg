# Cartesian impedance command of a supple policy (Rozo et al. 2013, Eq. 5).
std_msgs/Header header
# translational stiffness, 3x3 row-major, N/m
float64[9] stiffness
# translational damping, 3x3 row-major, N s/m
float64[9] damping
# force command, N
geometry_msgs/Vector3 force
# activation weight of each model component
float64[] activations
# true while an input is stale and the command ramps to the safe stiffness
bool safe_mode
