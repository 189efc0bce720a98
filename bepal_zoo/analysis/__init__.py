"""Analysis commands: decoded beliefs (beliefs, belief_correlation), agents played on other envs (transfer), the
statistics over seeds (statistics) and a 2x2 of run labels with its effects (two_by_two)."""
