"""A trial: the twin + an operator (virtual participant, scripted driver) + the task monitor,
composed above ``fourarm.sim`` and ``fourarm.operator``; its files."""
