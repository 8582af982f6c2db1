"""Causal controllers: the baselines (`ocp.control.baseline`) and the receding horizon
(`ocp.control.receding`), on the loop they share (`ocp.control.causal`). The schedule map,
which learns from the optimiser's schedules and drives on the same loop, sits above the
optimiser as `ocp.schedule_map`."""
