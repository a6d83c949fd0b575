# The probability of one goal of the plan library.
string goal
float64 probability
