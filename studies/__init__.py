"""Studies and benchmarks of the CCR stack, kept out of the installed runtime packages.

Each module runs from the repository root as ``python -m studies.<name>`` (``make bench`` runs
them all) and imports the packages under src/ as any user would:

- ``bench_controller``: per-stage medians of the closed-loop step and ccr-simulate's real-time
  factor;
- ``bench_sim``: the simulator's core loop and ccr_sim_node's real-time factor;
- ``bench_lockstep``: the lockstep sim graph's period, by stage, by process and per executor;
- ``bench_model_source``: the controller's 25 Hz update with its own model, CPU per update;
- ``with_busy_loops``: any command beside one busy loop per core (not part of ``make bench``:
  it takes the command to run);
- ``bench_driver``: the AX-12A driver's cycle time on the bus emulator;
- ``bench_recorder``: messages per second the MCAP recording path sustains;
- ``gain_stability``: the spectral radius of the sampled closed loop, the evidence behind the
  default gains (docs/gains.md);
- ``bench_elastica``: the side-by-side cantilever run against PyElastica (needs
  requirements-bench.txt);
- ``adaptive_study``: the adaptive law against nominal and the oracle over true inertias
  0.5-1.5 x, reachable random references and 60 s runs, with PASS/FAIL per criterion
  (docs/adaptive_control.md; about 10 minutes).
"""
