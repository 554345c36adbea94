"""Studies and benchmarks of the CCR stack, kept out of the installed runtime packages.

Each module runs from the repository root as ``python -m studies.<name>`` (``make bench`` runs
them all) and imports the packages under src/ as any user would:

- ``bench_controller``: per-stage medians of the closed-loop step and ccr-simulate's real-time
  factor;
- ``bench_sim``: the simulator's core loop and ccr_sim_node's real-time factor;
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
