# One hypothesis of which model an object is and where it stands.

# Name of the object model in the model library.
string model

# The object (model) frame in the world frame (m, unit quaternion) with the ROS covariance
# (6x6 row-major over x, y, z and rotations about the world X, Y, Z axes; m^2, m rad, rad^2).
geometry_msgs/PoseWithCovariance pose

# Covariance of the object frame's differential location in its own frame (SPmodel), 6x6
# row-major; m^2, m rad, rad^2. In a Recognize or RecognizeScene result, the one the
# precision is judged by (the sensed features' alone when precision_from is features or
# the footprint is doubted); on /april/hypotheses, the recognizer's (footprint included).
float64[36] spmodel_covariance

# Which sensed features were paired with which model features; a sensed feature taken as
# spurious (the null branch) has an empty model_feature.
FeaturePairing[] pairings

# The log evidence of the hypothesis (natural log; higher is better, comparable between
# the hypotheses of one array), and its probability among them (equal model priors).
float64 score
float64 probability

# Whether the hypothesis takes the vision's footprint for a gross error (the footprint's
# null branch): located by the sensed features, the footprint's deviations
# OUTLIER_SCALE times wider (april_recognition.recognizer). A place the footprint trusted
# and left out both give is one hypothesis: the location and this flag are its likelier
# branch's, its score and probability both branches'.
bool footprint_left_out
