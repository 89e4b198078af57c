"""`minicity soak SCENARIO --minutes M --out DIR`: hours of closed-loop traffic under faults.

A hil run of the scenario's cars lapping their closed paths for M minutes while the link's
fault rules change every 10–30 s and a process is killed, hung or restarted every few
minutes (`plan`); the runner's watchers change the rules and sample every process's memory
(`watchers`); afterwards the log alone says what happened (`report`, `plot`).
"""
