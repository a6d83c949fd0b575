# An activity recognised from perception and sent to goal recognition (topic /parc/activity).
std_msgs/Header header
# terminal symbol of the plan library, e.g. "Hold(mug)"
string symbol
float64 confidence
builtin_interfaces/Time start
builtin_interfaces/Time end
int64 frame_start
int64 frame_end
