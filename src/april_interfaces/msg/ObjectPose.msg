# Where one object of the scene is: the ground truth (for evaluation only), or the
# recognition's answer for it (its best hypothesis).

# The scene's name for the object, and its model in the model library.
string name
string model

# The model frame in the header frame of the array that carries it (m, unit quaternion).
geometry_msgs/Pose pose
