# The predicted next action, for a robot that wants to assist (topic /parc/next_action).
std_msgs/Header header
# the most probable next action ("" when none is predicted) and its probability
string action
float64 probability
# the goal it serves best (the belief's top goal)
string goal
# all predicted next actions, best first (the first is `action`)
ActionProbability[] alternatives
