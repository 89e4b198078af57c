"""Orchestration: the `minicity` command, runs, campaigns, deployments and benchmarks — above
the process packages, which stand on the runtime (`minicity`) and the schemas."""
