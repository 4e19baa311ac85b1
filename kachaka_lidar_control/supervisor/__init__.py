"""Supervisor: the state machine, classifier, watchdog, planner fallback and audit trail."""
