"""The mainframe: road map, coordination planner, coordinators, CAV threads."""
