# One predicted action (a terminal symbol of the plan library, e.g. "Hold(mug)") and its probability.
string action
float64 probability
