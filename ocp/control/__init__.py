"""Causal controllers: the baselines (`ocp.control.baseline`) and the schedule map
(`ocp.control.schedule_map`), on the loop they share (`ocp.control.causal`)."""
