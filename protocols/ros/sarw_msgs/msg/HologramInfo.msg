string hologram_id
string model_hash
string owner
uint64 version
geometry_msgs/Pose pose
