"""Supervisor (thesis ch. 5, 17): the walk state machine A-F of Fig. 5.3."""
