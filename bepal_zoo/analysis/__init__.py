"""Analysis commands: decoded beliefs (beliefs, belief_correlation) and agents played on other envs (transfer)."""
