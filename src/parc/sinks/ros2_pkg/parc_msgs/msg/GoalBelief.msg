# P(goal | observations so far), published by PARC after every observation (topic /parc/goal_belief).
std_msgs/Header header
# number of observations the belief is conditioned on
uint32 n_observations
# the most probable goal (ties go to the goal listed first in the library)
string top_goal
# every goal of the library, in library order; probabilities sum to 1
GoalProbability[] goals
# most probable next true actions, best first
ActionProbability[] next_actions
# most probable next observed symbols (noise included), best first
ActionProbability[] next_symbols
# e.g. "rebuilt", "unknown_symbol", "finished"
string[] flags
