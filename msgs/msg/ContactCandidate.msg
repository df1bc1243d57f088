# One stable fingertip grasp from the contact synthesizer (report chapter 2).
# Frame 'world'; one entry per finger in the order left, right, thumb.
int32[] faces                         # face index of the target under each finger
string grasp_class                    # parallel | nearly_parallel | convex | concave
string method                         # infinity (focus at infinity) | exact (exact focus point)
geometry_msgs/Point[] points          # surface contact points
geometry_msgs/Point[] centres         # fingertip centres (on the object grown by the fingertip radius)
geometry_msgs/Vector3[] normals       # inward unit surface normals
geometry_msgs/Point[] region_starts   # contact region of each fingertip centre, a segment
geometry_msgs/Point[] region_ends
float64[] region_sizes                # m
float64[] effective_friction
geometry_msgs/Vector3 plane_normal    # grasp plane: plane_normal . x = plane_offset
float64 plane_offset
geometry_msgs/Vector3 approach_from   # unit vector from the grasp plane towards the palm
bool focus_at_infinity
geometry_msgs/Point focus
geometry_msgs/Vector3 force_direction # when the focus is at infinity
float64 leeway                        # rad, largest over in-plane axes
geometry_msgs/Vector3 leeway_axis
float64 epsilon                       # Ferrari-Canny quality; NaN: not worked out (a stage's input)
