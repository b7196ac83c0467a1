# One pairing of a sensed feature with a feature of an object model.

# Feature.id of the sensed feature.
uint32 sensed_id

# Name of the model feature, as the model library names it (e.g. "edge_3", "face_top").
string model_feature
