"""Studies over many flights: sweeps and their report, the latency measurement and tables, the
delay-margin models, the FNN evaluation and the demo."""
